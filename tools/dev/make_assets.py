"""Regenerate assets/quadrotor.stl (deterministic: rerunning gives identical bytes)."""

from __future__ import annotations

import hashlib

from swarm_sim.sim.mesh import ASSET_DIR, MESH_FILE, build_quadrotor_mesh


def main() -> None:
    mesh = build_quadrotor_mesh()
    data = mesh.export(file_type="stl")
    ASSET_DIR.mkdir(exist_ok=True)
    path = ASSET_DIR / MESH_FILE
    path.write_bytes(data)
    print(
        f"wrote {path} ({len(mesh.vertices)} vertices, {len(mesh.faces)} faces, sha256 {hashlib.sha256(data).hexdigest()[:16]})"
    )


if __name__ == "__main__":
    main()
