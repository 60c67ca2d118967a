before = images["before_twist_1"][0]
after = images["after_twist_1"][0]
turn = (after.rotation - before.rotation) % 360
for obj in scene:
    if "twist all " + obj.texture + " objects" in prompt:
        pick_place(obj.center, obj.center, rotation=turn)
