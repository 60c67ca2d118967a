counts = {"any": 1, "one": 1, "two": 2, "three": 3}
blocks = find(scene, shape="small block", texture=images["swept_obj"][0].texture)
count = len(blocks)
for word in counts:
    if "Sweep " + word + " " in prompt:
        count = counts[word]
bounds = match(images["bounds"][0], scene)
line = match(images["constraint"][0], scene)
front_first = []
for block in blocks:
    front_first = front_first + [[block.center[1], block.center[0]]]
for y, x in sorted(front_first, reverse=True)[:count]:
    if x > line.center[0]:
        lane = (line.center[0] + line.width / 2 + bounds.center[0] + bounds.width / 2 - 40) / 2
    else:
        lane = (line.center[0] - line.width / 2 + bounds.center[0] - bounds.width / 2 + 40) / 2
    start = [x, y - 25]
    if abs(x - lane) > 25:
        side = 1 if lane > x else -1
        sweep(start, [lane + 65 * side, start[1]])
        start = [lane, start[1]]
    sweep(start, [lane, bounds.center[1] + 70])
