item = match(images["dragged_obj_1"][0], scene)
base = match(images["base_obj"][0], scene)
pick_place(item.center, base.center)
