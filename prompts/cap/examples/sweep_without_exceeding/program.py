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
    lane = min(max(x, bounds.center[0] - 170), bounds.center[0] + 170)
    sweep([x, y - 25], [lane, line.center[1] - 55])
