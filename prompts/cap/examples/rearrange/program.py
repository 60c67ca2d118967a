for goal in images["scene"]:
    item = match(goal, scene)
    pick_place(item.center, goal.center)
