"""render_mode="human": the frames of feint's headless renderer shown in a
Tk window on the X display (``$DISPLAY``; a desktop, or a virtual one such
as Xvfb). Without a display it is an error at construction, naming the fix."""

import os

import numpy as np

_root = None  # one Tk interpreter per process, hidden; each window is a Toplevel of it


def _tk():
    try:
        import tkinter
    except ImportError as e:
        raise RuntimeError(
            f'render_mode="human" shows frames through tkinter, which this Python lacks ({e})\n'
            '  fix: install Python\'s Tk support (Debian: apt-get install python3-tk), or use render_mode="rgb_array"'
        ) from None
    return tkinter


class Window:
    """A window showing RGB frames (height x width x 3, uint8)."""

    @staticmethod
    def check_display():
        if not os.environ.get("DISPLAY"):
            raise RuntimeError(
                'render_mode="human" needs a display, and $DISPLAY is not set\n'
                '  fix: run on a desktop or under a virtual display (xvfb-run python ...), or use render_mode="rgb_array"'
            )
        _tk()

    def __init__(self, title, width, height):
        global _root
        tkinter = _tk()
        if _root is None:
            try:
                _root = tkinter.Tk()
            except tkinter.TclError as e:
                raise RuntimeError(
                    f'render_mode="human": no window on display {os.environ.get("DISPLAY")!r} ({e})\n'
                    '  fix: check that the display runs and accepts this user, or use render_mode="rgb_array"'
                ) from None
            _root.withdraw()
        self._tk = tkinter
        self._top = tkinter.Toplevel(_root)
        self._top.title(title)
        self._top.geometry(f"{width}x{height}")
        self._label = tkinter.Label(self._top, borderwidth=0)
        self._label.pack()
        self._image = None

    def show(self, frame):
        height, width, _ = frame.shape
        header = f"P6 {width} {height} 255\n".encode()
        data = header + np.ascontiguousarray(frame).tobytes()
        try:
            self._image = self._tk.PhotoImage(master=self._top, data=data, format="PPM")
            self._label.configure(image=self._image)
            self._top.update()
        except self._tk.TclError:
            pass  # the user closed the window: the game goes on without it

    def close(self):
        try:
            self._top.destroy()
            _root.update()
        except self._tk.TclError:
            pass  # already gone (the user closed it)
