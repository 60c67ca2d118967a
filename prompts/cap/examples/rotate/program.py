item = match(images["dragged_obj"][0], scene)
for angle in range(1, 360):
    if " " + str(angle) + " degrees" in prompt:
        turn = angle
pick_place(item.center, item.center, rotation=turn)
