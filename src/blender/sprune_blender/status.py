"""What the add-on tells the user while it works: the preparation of an
object in the status bar, and its messages in Blender's report.

An interactive render runs the render handlers in the render job's thread,
with no window in their context, where neither the status bar nor an
operator may be touched. So the handlers only record (show(), report()),
and deliver(), a timer on the main thread (registered by register(), and
run by Blender beside the render while the interface is locked), puts what
was recorded in every window's status bar, the cursor's progress and the
report. In background mode there is no status bar: show() prints a line
instead, and report(), called on the main thread, reports at once."""
import threading
import time

import bpy

INTERVAL = 0.25  # seconds between the timer's runs while something is shown
IDLE_INTERVAL = 1.0

lock = threading.Lock()
# What the main thread has yet to show: the preparation under way (its
# text, step of steps, and when it began), whether it is on the screen,
# and the messages not yet reported.
state = {"text": None, "step": 0, "steps": 1, "since": 0.0, "shown": False, "messages": []}


def on_main_thread():
    return threading.current_thread() is threading.main_thread()


def show(text, step=0, steps=1):
    """Shows text (e.g. "sprune: calibrating 'tree'") in the status bar, with
    its elapsed seconds, as step of steps in the cursor's progress, until
    show(None). Callable from any thread."""
    with lock:
        changed = text != state["text"]
        if changed:
            state["since"] = time.monotonic()
        state.update(text=text, step=step, steps=max(1, steps))
    if changed and text is not None and bpy.app.background:
        print("%s (step %d of %d)" % (text, step + 1, max(1, steps)))


def preparing(name):
    """A progress(stage, seconds) for cache.prepare that shows the
    preparation of the object called name."""
    def progress(stage, seconds):
        show("sprune: %s %s" % ("preparing" if stage == "prepare" else "calibrating", name),
             0 if stage == "prepare" else 1, 2)
    return progress


def report(message):
    """Puts message in Blender's report as a warning ("sprune: message"):
    in background mode at once, else at the timer's next run (on the main
    thread, with a window)."""
    if bpy.app.background and on_main_thread():
        deliver_report(message)
    else:
        with lock:
            state["messages"].append(message)


def deliver_report(message, window=None):
    """Reports message: in window's report where a window is given (the
    operator invoked, as modal, so that the window manager takes its
    report), else (background mode) to the console."""
    try:
        if window is not None:
            with bpy.context.temp_override(window=window, screen=window.screen):
                bpy.ops.sprune.report("INVOKE_DEFAULT", message=message)
        else:
            bpy.ops.sprune.report(message=message)
    except Exception:  # no operator to call (the add-on half registered): the console
        print("sprune: " + message)


def status_text(now=None):
    """The status bar's text for the preparation under way, or None."""
    with lock:
        text, since = state["text"], state["since"]
    if text is None:
        return None
    return "%s (%.0f s)" % (text, (time.monotonic() if now is None else now) - since)


def deliver(window_manager=None):
    """The timer: shows the preparation under way in each window's status
    bar and the cursor's progress (or clears both when it is over) and
    reports the recorded messages. Returns the seconds to its next run.
    window_manager: Blender's (bpy.context.window_manager) unless given."""
    wm = window_manager if window_manager is not None else bpy.context.window_manager
    with lock:
        messages, state["messages"] = state["messages"], []
        step, steps, shown = state["step"], state["steps"], state["shown"]
    text = status_text()
    windows = list(wm.windows) if wm is not None else []
    window = windows[0] if windows and isinstance(windows[0], bpy.types.Window) else None
    for message in messages:
        deliver_report(message, window)
    if text is not None:
        for window in windows:
            window.workspace.status_text_set(text)
        if wm is not None:
            if not shown:
                wm.progress_begin(0, steps)
            wm.progress_update(step)
        with lock:
            state["shown"] = True
        return INTERVAL
    if shown:
        for window in windows:
            window.workspace.status_text_set(None)
        if wm is not None:
            wm.progress_end()
        with lock:
            state["shown"] = False
    return IDLE_INTERVAL


def timer():
    try:
        return deliver()
    except Exception as e:  # never raised into Blender's event loop (which would drop the timer)
        print("sprune: the status bar: %s: %s" % (type(e).__name__, e))
        return IDLE_INTERVAL


def register():
    if not bpy.app.background and not bpy.app.timers.is_registered(timer):
        bpy.app.timers.register(timer, first_interval=IDLE_INTERVAL, persistent=True)


def unregister():
    if bpy.app.timers.is_registered(timer):
        bpy.app.timers.unregister(timer)
