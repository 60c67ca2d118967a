for shown in images["scene"]:
    if "Put the " + shown.texture + " object" in prompt:
        item = match(shown, scene)
for obj in scene:
    if "into the " + obj.texture + " object" in prompt:
        base = obj
pick_place(item.center, base.center)
