"""One frame of viapoint's arm at fixed joint angles, rendered by mjx_mips.motion.render.render_frames
on the OpenGL backend mjx_mips.gl chooses, in a process of its own (MuJoCo reads MUJOCO_GL when it
is imported). Multisampling and shadows are off: with them GL implementations may differ over
whole regions (resolve filters, shadow-map bias); without them only at pixels whose centres lie
on an edge.

    python tests/_render_frame.py OUT.npy        # exit 77: no GL backend here (the line says why)
    python tests/_render_frame.py tests/data/render-viapoint.png   # remakes the stored picture
"""
import sys
from types import SimpleNamespace

import numpy as np

from mjx_mips import gl

Q = [0.9, -0.6, 0.5, -0.4, 0.3]  # viapoint's 5 joints, radians: a bent arm
SIZE = (192, 256)


def main(path: str) -> int:
    try:
        gl.choose()
    except gl.NoGL as e:
        print(e, file=sys.stderr)
        return 77
    from mjx_mips.motion import render
    from mjx_mips.tasks import get_task

    task = get_task("viapoint")

    def load_model():
        m = task.load_model()
        m.vis.quality.offsamples = 0
        m.light_castshadow[:] = False
        return m

    plain = SimpleNamespace(load_model=load_model, ee_site=task.ee_site, targets=task.targets)
    frame = render.render_frames(plain, np.asarray(Q, np.float64)[None, None], every=1, size=SIZE)[0]
    if path.endswith(".png"):
        from PIL import Image

        Image.fromarray(frame).save(path)
    else:
        np.save(path, frame)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
