# The demo scene's script, and the headless entry point for scripts and tests:
#
#   godot3-server --path service/clients/godot -- [--endpoint URL] [--subject NAME]
#       --seconds S --out OUT.json [--timeout T] [--fps N] [--sleep-us U] [--min-instances K]
#
# Follows the stream for S seconds from the first applied frame, then writes OUT.json and
# quits: 0 when frames were applied, 1 (with a message) when none came within T seconds
# (default 10) of the start. Engine frames are capped at N per second (default: twice the
# stream's rate, from the info message), so a headless run sleeps between frames instead of
# spinning a core; --fps 0 leaves the engine uncapped. Headless Godot also sleeps U µs after
# every engine frame (OS.low_processor_usage_mode_sleep_usec, 6900 by default).
# --min-instances K (for tests of reconnection): runs on past S seconds until frames from K
# server instances (mocapd restarted K - 1 times) were applied, or T seconds from the start.
#
# Without --out (the scene opened in the editor or run by `godot3`), it only shows the skeleton.
extends Spatial

var _out := ""
var _seconds := 5.0
var _timeout_s := 10.0
var _fps := -1  # -1: twice the stream's rate
var _start_ms := 0
var _first_ms := -1  # first applied frame: the window's start
var _first_received := 0
var _first_sequence := -1
var _last_ms := -1
var _lags_ms := []
var _done := false
var _options := {}
var _min_instances := 1
var _instances := []  # the server instance ids frames were applied from, in order

onready var _skeleton: MocapSkeleton = $MocapSkeleton


func _init():
	var args := OS.get_cmdline_args()
	var i := 0
	var options := {}
	while i < args.size():
		var arg: String = args[i]
		if arg.begins_with("--") and arg != "--" and i + 1 < args.size():
			options[arg.substr(2, arg.length() - 2)] = args[i + 1]
			i += 2
		else:
			i += 1
	_out = options.get("out", "")
	_seconds = float(options.get("seconds", "5"))
	_timeout_s = float(options.get("timeout", "10"))
	_fps = int(options.get("fps", "-1"))
	_min_instances = int(options.get("min-instances", "1"))
	_options = options
	Engine.target_fps = 120 if _fps < 0 else _fps
	# Headless Godot (no drawing) sleeps this long after every engine frame, 6.9 ms by default:
	# with --fps the cap alone sets the pace.
	if _options.has("sleep-us"):
		OS.low_processor_usage_mode_sleep_usec = int(_options["sleep-us"])


func _ready():
	if _options.has("endpoint"):
		_skeleton.endpoint = _options["endpoint"]
	if _options.has("subject"):
		_skeleton.subject = _options["subject"]
	if _out == "":
		return
	_skeleton.draw_joints = false
	_skeleton.connect("frame_applied", self, "_on_frame_applied")
	_start_ms = OS.get_ticks_msec()
	print("godot client: %s, subject %s, %.1f s into %s"
			% [_skeleton.endpoint, _skeleton.subject if _skeleton.subject != "" else "(first)",
			_seconds, _out])


func _on_frame_applied(sequence, lag_ms):
	var now := OS.get_ticks_msec()
	if _first_ms < 0:
		_first_ms = now
		_first_received = _skeleton.frames_received
		_first_sequence = sequence
		if _fps < 0 and _skeleton.frame_rate_hz > 0.0:
			Engine.target_fps = int(ceil(2.0 * _skeleton.frame_rate_hz))
	_last_ms = now
	_lags_ms.append(lag_ms)
	if not _skeleton.instance_id in _instances:
		_instances.append(_skeleton.instance_id)


func _process(_delta):
	if _out == "" or _done:
		return
	var now := OS.get_ticks_msec()
	if _first_ms < 0:
		if now - _start_ms > _timeout_s * 1000.0:
			_done = true
			var why := "nothing received" if _skeleton.frames_received == 0 \
					else "frames received, but none for subject '%s' (the server lists %s)" \
					% [_skeleton.subject, str(_skeleton.server_subjects)]
			printerr("godot client: no frame applied from %s within %.1f s: %s%s"
					% [_skeleton.endpoint, _timeout_s, why,
					"" if _skeleton.is_connected_to_server()
					else " (could not connect: is mocapd running with viewer.listen there?)"])
			get_tree().quit(1)
		return
	if (now - _first_ms >= _seconds * 1000.0
			and (_instances.size() >= _min_instances or now - _start_ms > _timeout_s * 1000.0)):
		_done = true
		get_tree().quit(_write())


func _percentile(sorted_values: Array, p: float) -> float:
	if sorted_values.empty():
		return 0.0
	var k := int(clamp(round(p * (sorted_values.size() - 1)), 0, sorted_values.size() - 1))
	return sorted_values[k]


func _vec(v: Vector3) -> Array:
	return [v.x, v.y, v.z]


func _write() -> int:
	var bones := {}
	var world := _skeleton.bone_world_positions()
	for name in world:
		bones[name] = _vec(world[name])
	var server_positions := {}
	var positions: Array = _skeleton.last_subject_frame.get("positions_m", [])
	for j in range(min(positions.size(), _skeleton.joint_names.size())):
		server_positions[_skeleton.joint_names[j]] = positions[j]
	var lags := _lags_ms.duplicate()
	lags.sort()
	var period_ms := 1000.0 / _skeleton.frame_rate_hz if _skeleton.frame_rate_hz > 0.0 else 0.0
	var lag := {"n": lags.size(), "p50": _percentile(lags, 0.5), "p99": _percentile(lags, 0.99),
			"max": _percentile(lags, 1.0)}
	var lag_periods := {}
	for key in ["p50", "p99", "max"]:
		lag_periods[key] = lag[key] / period_ms if period_ms > 0.0 else 0.0
	var window_s := (_last_ms - _first_ms) / 1000.0
	var received := _skeleton.frames_received - _first_received
	var result := {
		"endpoint": _skeleton.endpoint,
		"subject": _skeleton.followed_subject(),
		"frame_rate_hz": _skeleton.frame_rate_hz,
		"frames_received": _skeleton.frames_received,
		"frames_applied": _skeleton.frames_applied,
		"frames_skipped": _skeleton.frames_skipped,
		# The window from the first applied frame to the last: frames received in it, the
		# sequences the server published over it, and its length on this clock.
		"window": {"seconds": window_s, "frames_received": received,
				"first_sequence": _first_sequence, "last_sequence": _skeleton.last_sequence,
				"frames_per_s": received / window_s if window_s > 0.0 else 0.0},
		"sequence": _skeleton.last_sequence,
		"publish_time_ns": str(_skeleton.last_publish_time_ns),
		"positions_m": server_positions,
		"bones": bones,
		"lag_ms": lag,
		"lag_periods": lag_periods,
		"connections": _skeleton.connections,
		"instances": _instances,
		"clock": {"offset_ns": _skeleton.clock_offset_ns,
				"estimate_ns": _skeleton.clock_offset_estimate_ns,
				"round_trip_ns": _skeleton.clock_rtt_ns},
		"engine_target_fps": Engine.target_fps,
		"engine_frames": Engine.get_idle_frames(),
	}
	var file := File.new()
	var err := file.open(_out, File.WRITE)
	if err != OK:
		printerr("godot client: cannot write %s (error %d)" % [_out, err])
		return 1
	file.store_string(JSON.print(result, "  ") + "\n")
	file.close()
	print("godot client: %d frames received (%.1f/s over %.2f s), %d applied, lag p50 %.2f ms "
			% [_skeleton.frames_received, result.window.frames_per_s, window_s,
			_skeleton.frames_applied, lag.p50]
			+ "(%.2f periods), max %.2f ms; wrote %s" % [lag_periods.p50, lag.max, _out])
	return 0
