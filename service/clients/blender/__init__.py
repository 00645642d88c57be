"""mocapd live link for Blender: connect to a mocapd, pick a subject, watch an armature follow
the stream live, record takes into actions. View3D > Sidebar (N) > Mocap.

Install: see README.md in this folder (a zip made by package.py, or this folder linked into
Blender's add-ons folder). Needs Debian's python3-zmq and python3-protobuf (Blender uses the
system's Python).
"""
bl_info = {
    "name": "mocapd live link",
    "author": "mocapd",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > Mocap",
    "description": "Drive an armature live from a mocapd stream and record it into actions",
    "category": "Animation",
}

import time

import bpy

from . import mocap_link

# The live connection: one per Blender session, owned by the modal operator's timer.
_link = None
_status = {"text": "not connected", "lag": 0.0, "lag_max": 0.0, "window_start": 0.0}
_subject_items = []  # Blender keeps only pointers to enum item strings: hold them here.


def _subjects(self, context):
    _subject_items[:] = [("*", "first subject", "the first subject in each frame")]
    if _link is not None:
        _subject_items.extend((s, s, "") for s in _link.subjects())
    return _subject_items


def _subject_changed(self, context):
    if _link is not None:
        wanted = "" if self.subject == "*" else self.subject
        if wanted != _link.subject:
            if _link.take is not None:
                _link.stop_recording()
            _link.subject = wanted
            _link.rig = None  # a new armature for the new subject at its next frame


class MocapLinkSettings(bpy.types.PropertyGroup):
    endpoint: bpy.props.StringProperty(
        name="Endpoint", default="tcp://127.0.0.1:5570",
        description="mocapd's data (PUB) endpoint; the control socket is on the next port")
    server_key: bpy.props.StringProperty(
        name="Server key", subtype="FILE_PATH", default="",
        description="mocapd's CURVE public key file (server.pub), when it binds beyond loopback")
    subject: bpy.props.EnumProperty(name="Subject", items=_subjects, update=_subject_changed)
    update_hz: bpy.props.FloatProperty(
        name="Update rate", default=120.0, min=10.0, max=500.0,
        description="how often the timer drains the socket and poses the armature (Hz)")


class MOCAP_OT_connect(bpy.types.Operator):
    """Connect to mocapd and drive an armature live"""
    bl_idname = "mocap.connect"
    bl_label = "Connect"

    _timer = None
    _owned = None  # the link this operator's timer drives

    def execute(self, context):
        global _link
        if _link is not None:
            self.report({"WARNING"}, "already connected")
            return {"CANCELLED"}
        settings = context.scene.mocap_link
        try:
            key = None
            if settings.server_key:
                key = mocap_link.subscriber.read_server_key(bpy.path.abspath(settings.server_key))
            subject = "" if settings.subject == "*" else settings.subject
            _link = mocap_link.Link(settings.endpoint, server_key=key, subject=subject,
                                    snapshot_timeout_s=3.0)
        except (OSError, ValueError, TimeoutError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        _status["text"] = "connected: %s, %.0f fps" % (", ".join(_link.subjects()) or "no subject",
                                                       _link.fps)
        self._owned = _link
        self._timer = context.window_manager.event_timer_add(1.0 / settings.update_hz,
                                                             window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if _link is None or _link is not self._owned:  # disconnected (and maybe reconnected)
            context.window_manager.event_timer_remove(self._timer)
            return {"FINISHED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            frame = _link.update(0)  # drain the socket, pose with the newest frame
        except Exception as e:  # the link is gone; keep Blender running
            self.report({"ERROR"}, "mocapd link: %s" % e)
            disconnect()
            context.window_manager.event_timer_remove(self._timer)
            return {"CANCELLED"}
        if frame is not None:
            lag = mocap_link.lag_periods(frame, _link.fps)
            now = time.monotonic()
            if now - _status["window_start"] > 1.0:
                _status["window_start"], _status["lag_max"] = now, 0.0
            _status["lag"], _status["lag_max"] = lag, max(_status["lag_max"], lag)
            for area in context.screen.areas if context.screen else []:
                if area.type in ("VIEW_3D", "PROPERTIES"):
                    area.tag_redraw()
        return {"PASS_THROUGH"}


def disconnect():
    global _link
    link, _link = _link, None
    if link is None:
        return None
    result = link.stop_recording() if link.take is not None else None
    link.close()
    _status["text"] = "not connected"
    return result


class MOCAP_OT_disconnect(bpy.types.Operator):
    """Stop the live link (a take being recorded is written first)"""
    bl_idname = "mocap.disconnect"
    bl_label = "Disconnect"

    def execute(self, context):
        result = disconnect()
        if result is not None:
            self.report({"INFO"}, "take written to action %s" % result[0].name)
        return {"FINISHED"}


class MOCAP_OT_record(bpy.types.Operator):
    """Start recording the live subject; press again to stop and write the take into an action
    (one keyframe per received frame)"""
    bl_idname = "mocap.record"
    bl_label = "Record"

    def execute(self, context):
        if _link is None:
            self.report({"ERROR"}, "not connected")
            return {"CANCELLED"}
        if _link.take is None:
            try:
                _link.start_recording()
            except RuntimeError as e:
                self.report({"ERROR"}, str(e))
                return {"CANCELLED"}
            return {"FINISHED"}
        result = _link.stop_recording()
        if result is None:
            self.report({"WARNING"}, "nothing recorded")
        else:
            action, take = result
            self.report({"INFO"}, "action %s: %d frames" % (action.name, len(take.sequences)))
        return {"FINISHED"}


class MOCAP_PT_panel(bpy.types.Panel):
    bl_label = "mocapd"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Mocap"

    def draw(self, context):
        settings = context.scene.mocap_link
        layout = self.layout
        col = layout.column()
        col.enabled = _link is None
        col.prop(settings, "endpoint")
        col.prop(settings, "server_key")
        col.prop(settings, "update_hz")
        layout.prop(settings, "subject")
        if _link is None:
            layout.operator("mocap.connect", icon="LINKED")
            layout.label(text=_status["text"])
            return
        layout.operator("mocap.disconnect", icon="UNLINKED")
        recording = _link.take is not None
        layout.operator("mocap.record", text="Stop recording" if recording else "Record",
                        icon="PAUSE" if recording else "REC", depress=recording)
        layout.label(text=_status["text"])
        layout.label(text="%s: %d frames, %d missed" % (
            _link.subject or "-", _link.frames_received, _link.sub.missed))
        layout.label(text="lag %.2f (max %.2f) frame periods" % (_status["lag"],
                                                                  _status["lag_max"]))
        if recording:
            layout.label(text="recording: %d frames" % len(_link.take.sequences))


classes = (MocapLinkSettings, MOCAP_OT_connect, MOCAP_OT_disconnect, MOCAP_OT_record,
           MOCAP_PT_panel)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.mocap_link = bpy.props.PointerProperty(type=MocapLinkSettings)
    mocap_link.fix_bvh_importer()  # so File > Import > BVH reads `mocap record-bvh` files


def unregister():
    disconnect()
    del bpy.types.Scene.mocap_link
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
