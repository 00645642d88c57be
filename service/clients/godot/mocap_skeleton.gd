# A Skeleton driven live by mocapd's viewer WebSocket (docs/protocol.md, section 11).
#
# Connects to `endpoint`, builds its bones from the `skeleton` message of `subject` (the first
# subject when empty), and poses them from the newest `frame` every engine frame: older frames
# that arrived since the last engine frame are counted and skipped, so the pose never falls
# behind the stream. Reconnects every `retry_interval_s` while the server is away.
#
# Axes: the wire's frame is Godot's (right-handed, Y up, metres), so nothing is converted.
# Godot 3 composes bone_global = parent_global * rest * pose. The rest of joint j is its
# offset_m (identity rotation), so for the frame's local transform (rotation q_j, translation
# t_j: translations_m for a translating joint, offset_m otherwise) the pose is
# Transform(Basis(q_j), t_j - offset_m_j).
#
# Needs nothing but Godot 3.2's WebSocketClient and JSON (no ZeroMQ, no GDNative).
extends Skeleton
class_name MocapSkeleton

# A frame was applied: its sequence, and the time from its publication on the server to its
# application here in ms (clock offset from ping/pong, section 11).
signal frame_applied(sequence, lag_ms)
# Bones were (re)built from a skeleton message.
signal skeleton_built(subject, joint_count)
signal connected(url)
signal disconnected(url)

export var endpoint := "ws://127.0.0.1:8080/ws"
# The subject to follow; "" follows the first subject the server lists. May change at run time
# (the bones are rebuilt from that subject's skeleton).
export var subject := ""
export var retry_interval_s := 1.0
# Small spheres at the joints, so the skeleton shows without a mesh bound to it.
export var draw_joints := true
export var joint_radius_m := 0.03

# Counters and the last applied frame, for a game's HUD or a test.
var frames_received := 0  # frame messages received (applied or skipped)
var frames_applied := 0
var frames_skipped := 0  # a newer frame arrived in the same engine frame
var last_sequence := -1
var last_publish_time_ns := 0
var last_lag_ms := 0.0
var last_subject_frame := {}  # the frame's entry for `subject`, as parsed
var frame_rate_hz := 0.0  # from the info message
var instance_id := ""  # the server's, from the info message (new every start)
var connections := 0  # connections made (1 + reconnections)
var server_subjects := []
var joint_names := PoolStringArray()
var clock_offset_ns := 0.0  # server clock - local clock, as applied to the lag
var clock_offset_estimate_ns := 0.0  # from the best ping/pong
var clock_rtt_ns := 0.0  # its round trip

var _client: WebSocketClient = null
var _connected := false
var _retry_at_ms := 0
var _followed := ""  # the subject whose bones are built
var _revision := ""  # instance_id/revision of the built skeleton
var _parents := PoolIntArray()
var _offsets := []  # Vector3 per joint
var _translating := PoolIntArray()  # joint index per entry of translations_m
var _warned_missing := false

# Clock: local wall time in ns from OS.get_ticks_usec() (monotonic) + an offset, as Godot 3 has
# no sub-ms wall clock. A sample (ticks t1, wall ms w, ticks t2) bounds the offset to
# [w - t2, w + 1 ms - t1); samples intersect to a tight interval, and one preempted between
# its reads only gives loose bounds. Sampled for a few ms at start, then once per engine frame
# (a sample outside the interval restarts it: the wall clock was stepped).
var _offset_low_us := 0
var _offset_high_us := -1  # < low: no sample yet
var _ping_id := 0
var _ping_sent := {}  # id -> local send time in ns
var _next_ping_ms := 0
var _pings_this_connection := 0
var _hello_at_ms := 0


func _ready():
	_anchor_clock()  # connects in the first _process: endpoint and subject may be set till then


func _exit_tree():
	if _client != null:
		_client.disconnect_from_host()
		_client = null


# Local wall-clock time (CLOCK_REALTIME) in ns.
func local_time_ns() -> int:
	return (OS.get_ticks_usec() + (_offset_low_us + _offset_high_us) / 2) * 1000


func is_connected_to_server() -> bool:
	return _connected


# The subject whose bones are built ("" before its skeleton message).
func followed_subject() -> String:
	return _followed


# Drops the connection and connects again (to a new endpoint, say) in the next _process.
func reconnect():
	if _client != null:
		_client.disconnect_from_host()
		_client = null
	if _connected:
		_connected = false
		emit_signal("disconnected", endpoint)
	_retry_at_ms = 0


# The world position of every bone, by name (this node's global transform applied).
func bone_world_positions() -> Dictionary:
	var out := {}
	for b in range(get_bone_count()):
		out[get_bone_name(b)] = global_transform.xform(get_bone_global_pose(b).origin)
	return out


func _anchor_clock():
	var until_us := OS.get_ticks_usec() + 5000
	while OS.get_ticks_usec() < until_us:
		_sample_clock()


func _sample_clock():
	var t1 := OS.get_ticks_usec()
	var wall_us := OS.get_system_time_msecs() * 1000
	var t2 := OS.get_ticks_usec()
	var low := wall_us - t2
	var high := wall_us + 999 - t1
	if _offset_high_us < _offset_low_us or low > _offset_high_us or high < _offset_low_us:
		_offset_low_us = low
		_offset_high_us = high
	else:
		_offset_low_us = int(max(_offset_low_us, low))
		_offset_high_us = int(min(_offset_high_us, high))


func _connect_now():
	_client = WebSocketClient.new()
	# Frames are a few kB; room for a second of them if an engine frame stalls.
	_client.set_buffers(1024, 1024, 64, 64)
	var err := _client.connect_to_url(endpoint)
	if err != OK:
		push_warning("MocapSkeleton: cannot connect to %s (error %d)" % [endpoint, err])
		_client = null
	_retry_at_ms = OS.get_ticks_msec() + int(retry_interval_s * 1000)


func _process(_delta):
	_sample_clock()
	if _client == null:
		if OS.get_ticks_msec() >= _retry_at_ms:
			_connect_now()
		return
	_client.poll()
	var status := _client.get_connection_status()
	if status == NetworkedMultiplayerPeer.CONNECTION_DISCONNECTED:
		if _connected:
			_connected = false
			emit_signal("disconnected", endpoint)
		_client = null  # retried after retry_interval_s
		_retry_at_ms = OS.get_ticks_msec() + int(retry_interval_s * 1000)
		return
	if status != NetworkedMultiplayerPeer.CONNECTION_CONNECTED:
		return
	var peer := _client.get_peer(1)
	if not _connected:
		_connected = true
		connections += 1
		_ping_sent.clear()
		clock_rtt_ns = 0.0
		_next_ping_ms = 0
		_pings_this_connection = 0
		_hello_at_ms = OS.get_ticks_msec() + 1000  # the skeletons come on connect anyway
		peer.set_write_mode(WebSocketPeer.WRITE_MODE_TEXT)
		emit_signal("connected", endpoint)
	# Drain: every message in order, but only the newest frame is parsed and applied.
	var newest := ""
	while peer.get_available_packet_count() > 0:
		var text := peer.get_packet().get_string_from_utf8()
		if text.begins_with("{\"type\":\"frame\""):
			frames_received += 1
			if newest != "":
				frames_skipped += 1
			newest = text
		else:
			_handle_message(text)
	if newest != "":
		var parsed := JSON.parse(newest)
		if parsed.error == OK and typeof(parsed.result) == TYPE_DICTIONARY:
			_apply_frame(parsed.result)
	# `subject` changed to one whose bones are not built: ask for the skeletons again.
	var wanted := _wanted_subject()
	if wanted != "" and wanted != _followed and OS.get_ticks_msec() >= _hello_at_ms:
		peer.put_packet("{\"type\":\"hello\"}".to_utf8())
		_hello_at_ms = OS.get_ticks_msec() + 1000
	if OS.get_ticks_msec() >= _next_ping_ms and _ping_sent.size() < 8:
		_ping_id += 1
		_pings_this_connection += 1
		_ping_sent[_ping_id] = local_time_ns()
		peer.put_packet(("{\"type\":\"ping\",\"id\":%d}" % _ping_id).to_utf8())
		# Five quick samples after connecting, then one every 2 s.
		_next_ping_ms = OS.get_ticks_msec() + (100 if _pings_this_connection < 5 else 2000)


func _handle_message(text: String):
	var parsed := JSON.parse(text)
	if parsed.error != OK or typeof(parsed.result) != TYPE_DICTIONARY:
		push_warning("MocapSkeleton: a message from %s is not a JSON object" % endpoint)
		return
	var message: Dictionary = parsed.result
	match message.get("type", ""):
		"info":
			frame_rate_hz = float(message.get("frame_rate_hz", 0.0))
			instance_id = str(message.get("instance_id", ""))
			server_subjects = message.get("subjects", [])
		"skeleton":
			_on_skeleton(message)
		"frame":  # a server that orders keys differently: applied as it comes
			frames_received += 1
			_apply_frame(message)
		"pong":
			_on_pong(message)
		"error":
			push_warning("MocapSkeleton: %s says: %s" % [endpoint, message.get("error", "")])


func _wanted_subject() -> String:
	if subject != "":
		return subject
	if server_subjects.size() > 0:
		return str(server_subjects[0])
	return _followed


func _on_skeleton(message: Dictionary):
	var name := str(message.get("subject", ""))
	var wanted := _wanted_subject()
	if wanted == "":
		wanted = name  # no info yet: the first skeleton
	if name != wanted:
		return
	# Revisions count per server instance: a restarted mocapd may bring another skeleton.
	var revision := "%s/%d" % [instance_id, int(message.get("revision", 0))]
	if name == _followed and revision == _revision:
		return
	var joints: Array = message.get("joints", [])
	clear_bones()
	for child in get_children():
		if child.has_meta("mocap_joint"):
			child.queue_free()
	_parents = PoolIntArray()
	_offsets = []
	_translating = PoolIntArray()
	joint_names = PoolStringArray()
	for j in range(joints.size()):
		var joint: Dictionary = joints[j]
		var parent := int(joint.get("parent", -1))
		if parent >= j:
			push_warning("MocapSkeleton: skeleton of %s: joint %d's parent %d does not come first"
					% [name, j, parent])
			clear_bones()
			_followed = ""
			return
		var o: Array = joint.get("offset_m", [0, 0, 0])
		var offset := Vector3(o[0], o[1], o[2])
		# Godot refuses ':' and '/' in bone names.
		var bone_name := str(joint.get("name", "joint%d" % j)).replace(":", "_").replace("/", "_")
		add_bone(bone_name)
		set_bone_parent(j, parent)
		set_bone_rest(j, Transform(Basis(), offset))
		set_bone_pose(j, Transform())
		_parents.append(parent)
		_offsets.append(offset)
		joint_names.append(bone_name)
		if joint.get("translating", false):
			_translating.append(j)
		if draw_joints:
			_add_joint_marker(bone_name, joint.get("end_site", false))
	_followed = name
	_revision = revision
	_warned_missing = false
	emit_signal("skeleton_built", name, joints.size())


func _add_joint_marker(bone_name: String, end_site: bool):
	var attachment := BoneAttachment.new()
	attachment.bone_name = bone_name
	attachment.set_meta("mocap_joint", true)
	var mesh := SphereMesh.new()
	var radius := joint_radius_m * (0.6 if end_site else 1.0)
	mesh.radius = radius
	mesh.height = 2.0 * radius
	mesh.radial_segments = 12
	mesh.rings = 6
	var sphere := MeshInstance.new()
	sphere.mesh = mesh
	attachment.add_child(sphere)
	add_child(attachment)


func _apply_frame(frame: Dictionary):
	var wanted := _wanted_subject()
	if wanted == "" or wanted != _followed:
		return  # no bones for it yet (its skeleton message comes first on connect)
	var entry = null
	for s in frame.get("subjects", []):
		if typeof(s) == TYPE_DICTIONARY and s.get("name", "") == wanted:
			entry = s
			break
	if entry == null:
		if not _warned_missing:
			push_warning("MocapSkeleton: no subject %s in the frames of %s" % [wanted, endpoint])
			_warned_missing = true
		return
	var rotations: Array = entry.get("rotations", [])
	var translations: Array = entry.get("translations_m", [])
	var n := get_bone_count()
	if rotations.size() != n or translations.size() != _translating.size():
		return  # does not fit this skeleton: left as it was
	var local_t := []
	local_t.resize(n)
	for k in range(_translating.size()):
		var t: Array = translations[k]
		local_t[_translating[k]] = Vector3(t[0], t[1], t[2])
	for j in range(n):
		var q: Array = rotations[j]
		var rotation := Basis(Quat(q[0], q[1], q[2], q[3]))
		var translation := Vector3()
		if typeof(local_t[j]) == TYPE_VECTOR3:
			translation = local_t[j] - _offsets[j]
		set_bone_pose(j, Transform(rotation, translation))
	frames_applied += 1
	last_sequence = int(frame.get("sequence", -1))
	last_publish_time_ns = int(frame.get("publish_time_ns", 0))
	last_subject_frame = entry
	last_lag_ms = (local_time_ns() + clock_offset_ns - last_publish_time_ns) / 1e6
	emit_signal("frame_applied", last_sequence, last_lag_ms)


# Section 11's clock offset: server_time - (send + receive) / 2, from the round trip with the
# shortest time. That estimate is only good to half the round trip, and here a round trip
# includes up to an engine frame before the pong is read (on loopback: offsets of a few ms
# from clocks that are one). So the clocks are taken as one unless the estimate exceeds its
# own uncertainty, as for a remote server whose clock is off.
func _on_pong(message: Dictionary):
	var id := int(message.get("id", -1))
	if not _ping_sent.has(id):
		return
	var received_ns := local_time_ns()
	var sent_ns: int = _ping_sent[id]
	_ping_sent.erase(id)
	var rtt_ns := float(received_ns - sent_ns)
	if clock_rtt_ns <= 0.0 or rtt_ns < clock_rtt_ns:
		clock_offset_estimate_ns = (float(message.get("server_time_ns", 0.0))
				- (sent_ns + received_ns) / 2.0)
		clock_rtt_ns = rtt_ns
		clock_offset_ns = (clock_offset_estimate_ns
				if abs(clock_offset_estimate_ns) > rtt_ns / 2.0 else 0.0)
