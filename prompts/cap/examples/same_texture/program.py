base = match(images["base_obj"][0], scene)
for obj in find(scene, texture=base.texture):
    if obj.id != base.id:
        pick_place(obj.center, base.center)
