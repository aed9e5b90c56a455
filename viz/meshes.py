"""Which local files a view may carry: meshes and textures only from the model's own folder tree.

Pinocchio's meshcat loader embeds every mesh file a URDF names (``.dae``, ``.obj``, ``.stl``) and every
texture a Collada file names in its ``<init_from>``, base64, in what it sends: a self-contained page
(``view --html``) made from someone else's URDF would carry whatever local file that URDF points at
(``/etc/passwd``, ``~/.ssh/id_rsa`` renamed ``.obj``). So, before anything is sent, every such file
must be, after resolving symlinks and ``..``, inside the URDF's own folder tree or inside a folder the
user named (``view --mesh-dir DIR``, repeatable); be a regular file of at most MAX_EMBED_BYTES; and a
texture must be an image (PNG, JPEG, GIF, BMP or WebP by its first bytes). Anything else is a
SloshModelError naming the file.
"""
from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import SloshModelError

#: The mesh formats Pinocchio's meshcat loader embeds (by suffix, as it decides).
MESH_SUFFIXES = (".dae", ".obj", ".stl")
#: Largest mesh or texture embedded (bytes).
MAX_EMBED_BYTES = 64 * 2 ** 20
#: First bytes of the image formats a texture may have.
IMAGE_MAGIC = (b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff", b"GIF87a", b"GIF89a", b"BM")


def allowed_roots(source: str | os.PathLike, mesh_dirs=()) -> tuple[Path, ...]:
    """The folders files may be embedded from: the URDF's and each ``--mesh-dir`` (resolved)."""
    roots = [Path(source).resolve().parent]
    for d in mesh_dirs or ():
        p = Path(d).resolve()
        if not p.is_dir():
            raise SloshModelError(f"--mesh-dir {d}: not a directory")
        roots.append(p)
    return tuple(roots)


def _is_image(head: bytes) -> bool:
    return head.startswith(IMAGE_MAGIC) or (head[:4] == b"RIFF" and head[8:12] == b"WEBP")


def checked_file(path: str | os.PathLike, roots, what: str, source) -> Path:
    """``path`` resolved, if it is a regular file of bounded size inside one of ``roots``; else a
    SloshModelError naming it (and what names it)."""
    real = Path(path).resolve()
    pre = f"{source}: {what} {path}"
    if not any(real.is_relative_to(r) for r in roots):
        raise SloshModelError(f"{pre}: outside the model's folder {roots[0]}; refusing to embed it "
                              "(name its folder with --mesh-dir DIR if you trust it)")
    try:
        st = os.stat(real)
    except OSError as e:
        raise SloshModelError(f"{pre}: cannot read ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise SloshModelError(f"{pre}: not a regular file; refusing to embed it")
    if st.st_size > MAX_EMBED_BYTES:
        raise SloshModelError(f"{pre}: {st.st_size} bytes, more than the {MAX_EMBED_BYTES} embedded")
    return real


def collada_images(dae: Path, source) -> list[Path]:
    """The texture files a Collada mesh names (``library_images`` ``<init_from>``), resolved the way
    Pinocchio's loader resolves them (relative to the ``.dae``'s folder)."""
    try:
        root = ET.fromstring(dae.read_bytes())
    except (ET.ParseError, ValueError) as e:
        raise SloshModelError(f"{source}: mesh {dae}: not valid Collada XML ({e})") from None
    out = []
    for lib in (el for el in root.iter() if str(el.tag).endswith("library_images")):
        for el in lib.iter():
            if "init_from" in el.tag:
                text = (el.text or "").strip()
                if not text:
                    raise SloshModelError(f"{source}: mesh {dae}: empty <init_from>")
                out.append(Path(text) if Path(text).is_absolute() else dae.parent / text)
    return out


def check_geometry(geom, source, mesh_dirs=()) -> None:
    """Every mesh file and texture the geometry model would embed is allowed (see the module doc)."""
    roots = allowed_roots(source, mesh_dirs)
    for obj in geom.geometryObjects:
        mesh = obj.meshPath
        if not mesh or Path(mesh).suffix.lower() not in MESH_SUFFIXES:
            continue
        real = checked_file(mesh, roots, f"<visual> {obj.name!r} mesh", source)
        if real.suffix.lower() != ".dae":
            continue
        for img in collada_images(real, source):
            tex = checked_file(img, roots, f"texture of mesh {real.name}", source)
            with open(tex, "rb") as f:
                if not _is_image(f.read(12)):
                    raise SloshModelError(f"{source}: texture {img} of mesh {real.name}: not an image "
                                          "(PNG, JPEG, GIF, BMP or WebP); refusing to embed it")
