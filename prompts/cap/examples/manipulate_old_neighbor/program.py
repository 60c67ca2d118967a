item = match(images["dragged_obj"][0], scene)
base = match(images["base_obj"][0], scene)
steps = {"north": [0, 1], "south": [0, -1], "west": [-1, 0], "east": [1, 0]}
for word in steps:
    if "at its " + word in prompt:
        step = steps[word]
ahead = []
for obj in scene:
    dx = obj.center[0] - item.center[0]
    dy = obj.center[1] - item.center[1]
    along = dx * step[0] + dy * step[1]
    if obj.id != base.id and along > abs(dx * step[1] - dy * step[0]):
        ahead = ahead + [obj]
neighbour = nearest(ahead, item.center)
pick_place(item.center, base.center)
pick_place(neighbour.center, base.center)
