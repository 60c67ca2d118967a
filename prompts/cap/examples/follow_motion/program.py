item = match(images["dragged_obj"][0], scene)
here = item.center
for name in ["frame_1", "frame_2"]:
    there = match(item, images[name]).center
    pick_place(here, there)
    here = there
