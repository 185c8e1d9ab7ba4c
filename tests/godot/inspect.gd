# Run by tests/godot/godot_check.py inside a Godot 3 project whose editor has imported res://felt.glb:
#   godot3-server --path PROJECT --script res://inspect.gd
# Prints one line per mesh node and per surface, "FELT <json>", with what Godot built: primitive type,
# vertex and index counts, COLOR_0 min/max per channel and how many values lie strictly between 0 and 1,
# and the material's flags. Then "FELT_DONE".
extends SceneTree

func _init():
	var ps = load("res://felt.glb")
	if ps == null:
		print("FELT ", to_json({"load": "null"}))
	else:
		var root = ps.instance()
		print("FELT ", to_json({"root": root.get_class(), "name": root.name}))
		_walk(root)
		root.free()
	print("FELT_DONE")
	quit()

func _walk(n):
	if n is MeshInstance:
		var m = n.mesh
		var surfaces = m.get_surface_count() if m else 0
		print("FELT ", to_json({"node": n.name, "surfaces": surfaces}))
		for s in range(surfaces):
			_surface(n.name, m, s)
	for ch in n.get_children():
		_walk(ch)

func _surface(node, m, s):
	var a = m.surface_get_arrays(s)
	var v = a[Mesh.ARRAY_VERTEX]
	var c = a[Mesh.ARRAY_COLOR]
	var idx = a[Mesh.ARRAY_INDEX]
	var out = {"node": node, "surface": s, "primitive": m.surface_get_primitive_type(s),
		"vertices": v.size() if v else 0, "indices": idx.size() if idx else 0, "colors": c.size() if c else 0}
	if c and c.size() > 0:
		var lo = [1e9, 1e9, 1e9, 1e9]
		var hi = [-1e9, -1e9, -1e9, -1e9]
		var between = [0, 0, 0, 0]
		for col in c:
			var q = [col.r, col.g, col.b, col.a]
			for k in range(4):
				lo[k] = min(lo[k], q[k])
				hi[k] = max(hi[k], q[k])
				if q[k] > 0.0 and q[k] < 1.0:
					between[k] += 1
		out["color_min"] = lo
		out["color_max"] = hi
		out["color_between_0_and_1"] = between
	var mat = m.surface_get_material(s)
	if mat:
		out["material"] = mat.get_class()
		if mat is SpatialMaterial:
			out["vertex_color_use_as_albedo"] = mat.vertex_color_use_as_albedo
			out["unshaded"] = mat.flags_unshaded
			out["transparent"] = mat.flags_transparent
			out["alpha_scissor"] = mat.params_use_alpha_scissor
			out["alpha_scissor_threshold"] = mat.params_alpha_scissor_threshold
			out["cull_mode"] = mat.params_cull_mode
			var tex = mat.albedo_texture
			if tex:
				out["albedo_texture"] = [tex.get_width(), tex.get_height()]
				out["albedo_texture_srgb"] = mat.flags_albedo_tex_force_srgb
	print("FELT ", to_json(out))
