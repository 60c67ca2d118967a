item = find(scene, shape=images["dragged_obj_1"][0].shape)[0]
base = find(scene, shape=images["base_obj"][0].shape)[0]
pick_place(item.center, base.center)
