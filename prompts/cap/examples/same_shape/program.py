square_like = ["block", "shorter block", "frame", "container", "square", "pallet"]
circle_like = ["bowl", "pan", "ring", "round"]
base = match(images["base_obj"][0], scene)
profile = square_like if base.shape in square_like else circle_like
for obj in scene:
    if obj.id != base.id and obj.shape in profile:
        pick_place(obj.center, base.center)
