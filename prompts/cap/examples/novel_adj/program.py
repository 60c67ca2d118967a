more = images["demo_blicker_obj_1"][0]
less = images["demo_less_blicker_obj_1"][0]
pair = find(scene, shape=images["dragged_obj"][0].shape)
base = find(scene, shape=images["base_obj"][0].shape)[0]
first, second = pair
if more.height != less.height:
    first_is_more = (first.height < second.height) == (more.height < less.height)
else:
    first_is_more = (first.texture[:5] == "dark ") == (more.texture[:5] == "dark ")
if "Put the less " in prompt:
    first_is_more = not first_is_more
item = first if first_is_more else second
pick_place(item.center, base.center)
