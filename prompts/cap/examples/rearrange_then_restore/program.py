moves = []
for goal in images["scene"]:
    item = match(goal, scene)
    pick_place(item.center, goal.center)
    moves = moves + [[goal.center, item.center]]
for move in moves:
    pick_place(move[0], move[1])
