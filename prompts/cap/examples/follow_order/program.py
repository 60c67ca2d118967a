frames = [images["frame_0"], images["frame_1"], images["frame_2"]]
where = {}
for obj in scene:
    where[obj.id] = obj.center
for i in range(1, len(frames)):
    for shown in frames[i]:
        earlier = match(shown, frames[i - 1])
        if abs(shown.center[0] - earlier.center[0]) > 100:
            item = match(shown, scene)
            stack = nearest(frames[0], shown.center).center
            pick_place(where[item.id], stack)
            where[item.id] = stack
