"""Committed runs of results/ copied out for a test to edit: results/ holds its roots packed
(<root>.tar.xz or .zip, python sweeps/pack.py), so a run folder is taken out of the archive."""
import pathlib
import shutil
import tarfile
import zipfile

from mjx_mips.experiment.packed import FORMATS

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"


def copy_committed_run(root: str, member: str, dest: pathlib.Path) -> pathlib.Path:
    """results/<root>/<member> (a run folder, "viapoint/mi_em_blend/seed0") copied to dest, from
    the root's folder where results/ still holds one, else from its archive. -> dest."""
    folder = RESULTS / root / member
    if folder.is_dir():
        shutil.copytree(folder, dest)
        return dest
    prefix = f"{root}/{member}/"
    for suffix in FORMATS:
        archive = RESULTS / f"{root}{suffix}"
        if not archive.is_file():
            continue
        dest.mkdir(parents=True)
        if suffix == ".zip":
            with zipfile.ZipFile(archive) as z:
                for name in z.namelist():
                    if name.startswith(prefix) and not name.endswith("/"):
                        target = dest / name[len(prefix):]
                        target.parent.mkdir(parents=True, exist_ok=True)
                        target.write_bytes(z.read(name))
        else:
            with tarfile.open(archive) as t:
                for info in t.getmembers():
                    if info.name.startswith(prefix) and info.isfile():
                        target = dest / info.name[len(prefix):]
                        target.parent.mkdir(parents=True, exist_ok=True)
                        target.write_bytes(t.extractfile(info).read())
        if not any(dest.iterdir()):
            raise FileNotFoundError(f"{archive} holds no {prefix}")
        return dest
    raise FileNotFoundError(f"results/{root}: neither a folder nor an archive ({', '.join(FORMATS)})")
