"""Which OpenGL backend MuJoCo's offscreen renderer uses, chosen before mujoco is imported.

MuJoCo reads MUJOCO_GL once, when `import mujoco` runs, and a wrong one ends in a FatalError
traceback at the first frame. A stock Debian image has Mesa's EGL (libEGL.so.1, software
rendering) but no OSMesa, so nothing is assumed: each backend is tried in a child Python that
renders a 16 x 16 frame with mujoco.Renderer (the GL context and MuJoCo's rendering context on
it, as the command makes them), and the first that works is used. Making the context alone is
not enough: with glfw, a DISPLAY that cannot be opened (no X server there) makes glfw.init() and
the window fail with warnings only (pyGLFW's ERROR_REPORTING is 'warn'), so mujoco.GLContext
"succeeds" without a context and only mjr_makeContext fails, in the command. The probe makes
pyGLFW raise instead, so the failure's line is GLFW's own ("X11: Failed to open display :77").

    backend = choose()   # 'egl', 'osmesa' or 'glfw'; also os.environ["MUJOCO_GL"]

Order: MUJOCO_GL if the user set it (only that one), else glfw if there is a display, then egl,
then osmesa. None working: NoGL, one line naming each backend's failure and what to install.
"""
from __future__ import annotations

import os
import subprocess
import sys

CANDIDATES = ("egl", "osmesa")
INSTALL = ("install Mesa's EGL (Debian/Ubuntu: apt install libegl1 libgl1-mesa-dri) or OSMesa "
           "(apt install libosmesa6), or set MUJOCO_GL to a backend that works here")
_PROBE = ("import sys\n"
          "if sys.argv[1] == 'glfw':\n"
          "    import glfw\n"
          "    glfw.ERROR_REPORTING = 'raise'\n"  # its errors as exceptions, not warnings (see above)
          "import mujoco\n"
          "r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 16, 16)\n"
          "r.render()\n"
          "r.close()\n")


class NoGL(RuntimeError):
    """No OpenGL backend opens an offscreen context; the message is one line."""


def probe(backend: str, timeout: float = 60.0) -> str | None:
    """None if a child Python renders a frame offscreen with MUJOCO_GL=backend, else why not (the
    exception's line of its error output)."""
    env = dict(os.environ, MUJOCO_GL=backend)  # everything else as the command will have it
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE, backend], env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"no context within {timeout:.0f} s"
    if r.returncode == 0:
        return None
    # the exception's own line: not indented, not a traceback header (a failed context's __del__
    # can print a second, unrelated error after it)
    lines = [line.strip() for line in r.stderr.splitlines()
             if line.strip() and not line[0].isspace() and not line.startswith(("Traceback", "Exception ignored"))]
    return lines[0][:200] if lines else f"exit status {r.returncode}"


def candidates(environ) -> tuple[str, ...]:
    """The backends to try, in order (see the module's docstring)."""
    if environ.get("MUJOCO_GL", "").strip():
        return (environ["MUJOCO_GL"].strip().lower(),)
    return (("glfw",) if environ.get("DISPLAY") else ()) + CANDIDATES


def choose(environ=None, try_backend=probe) -> str:
    """The first backend of candidates(environ) that opens a context; sets environ["MUJOCO_GL"] to
    it. Once mujoco is imported its backend is fixed, so then it is returned untried. Raises NoGL."""
    environ = os.environ if environ is None else environ
    if "mujoco" in sys.modules:
        return environ.get("MUJOCO_GL", "") or "glfw"
    tried = []
    for backend in candidates(environ):
        why = try_backend(backend)
        if why is None:
            environ["MUJOCO_GL"] = backend
            return backend
        tried.append(f"{backend}: {why}")
    raise NoGL(f"no OpenGL backend opens an offscreen context ({'; '.join(tried)}); {INSTALL}")
