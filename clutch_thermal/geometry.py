"""Axisymmetric (r, z) geometry and structured quad meshes of one contact pair.

Coordinates: ``r`` radial [m], ``z`` axial [m], the friction surface at ``z = 0``.

* Facing: ``Ri <= r <= Re``, ``-t_f <= z <= 0``; ``z = -t_f`` is the cushion-spring side,
  i.e. the mid-plane of the disc where Figure 15 of the paper imposes the thermal symmetry
  (adiabatic) condition; ``r = Ri`` and ``r = Re`` are exposed to air.
* Pressure plate: ``Ri - o_i <= r <= Re + o_o``, ``0 <= z <= t(r)`` with a stepped thickness
  ``t(r)`` (thinner inner zone, section 5.1); every face except the friction ring
  ``Ri <= r <= Re, z = 0`` is exposed to air.

Both meshes share one radial node grid, so the facing and plate nodes on the friction surface
coincide (needed for the conjugate variant and the contact conductance).  The axial grid is
graded geometrically away from ``z = 0`` where the flux enters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skfem import MeshQuad

from clutch_core.geometry import FacingRadii
from clutch_thermal.params import ThermalParams

__all__ = ["ContactPairGeometry", "BodyMesh", "build_geometry", "graded_nodes", "segment_nodes"]


def segment_nodes(breaks: np.ndarray, size: float) -> np.ndarray:
    """Nodes covering sorted ``breaks`` with every break a node and spacing <= ``size``."""
    breaks = np.unique(np.asarray(breaks, dtype=float))
    out = [breaks[:1]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        n = max(1, int(np.ceil((b - a) / size - 1e-9)))
        out.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(out)


def graded_nodes(length: float, first: float, ratio: float, largest: float, breaks=()) -> np.ndarray:
    """Nodes on ``[0, length]``: sizes ``first, first*ratio, ...`` capped at ``largest``.

    Every value of ``breaks`` (inside the interval) is made a node; a layer cut by a break is
    split there, and tiny remainders (< 30 % of the local size) are merged.
    """
    pts = [0.0]
    h = first
    while pts[-1] < length - 1e-12:
        pts.append(min(pts[-1] + h, length))
        h = min(h * ratio, largest)
    pts = np.array(pts)
    # snap: remainder at the end
    if len(pts) > 2 and pts[-1] - pts[-2] < 0.3 * (pts[-2] - pts[-3]):
        pts = np.delete(pts, -2)
    for b in breaks:
        if 0.0 < b < length and np.min(np.abs(pts - b)) > 1e-12:
            i = np.searchsorted(pts, b)
            loc = pts[i] - pts[i - 1]
            pts = np.insert(pts, i, b)
            # merge a sliver next to the inserted break
            if pts[i + 1] - b < 0.3 * loc and i + 1 < len(pts) - 1:
                pts = np.delete(pts, i + 1)
            elif b - pts[i - 1] < 0.3 * loc and i - 1 > 0:
                pts = np.delete(pts, i - 1)
    return pts


@dataclass
class BodyMesh:
    """One body: mesh plus the boundary facet index sets (all arrays of facet ids)."""

    mesh: MeshQuad
    friction_facets: np.ndarray     # on z = 0, Ri <= r <= Re: heat input
    convective_facets: np.ndarray   # exposed to air
    adiabatic_facets: np.ndarray    # symmetry plane (facing back) - nothing is assembled


@dataclass
class ContactPairGeometry:
    radii: FacingRadii
    facing: BodyMesh
    plate: BodyMesh
    r_grid_m: np.ndarray            # the shared radial nodes
    plate_inner_m: float
    plate_outer_m: float
    plate_zone_edges_m: np.ndarray  # radii of the thickness steps
    plate_zone_thickness_m: np.ndarray
    facing_thickness_m: float

    def plate_thickness_at(self, r_m: np.ndarray) -> np.ndarray:
        idx = np.searchsorted(self.plate_zone_edges_m, np.asarray(r_m), side="right")
        return self.plate_zone_thickness_m[idx]

    def section_outline(self) -> dict[str, np.ndarray]:
        """Polylines (r, z) of the two sections for figures."""
        ri, re, tf = self.radii.inner_m, self.radii.outer_m, self.facing_thickness_m
        fac = np.array([[ri, -tf], [re, -tf], [re, 0.0], [ri, 0.0], [ri, -tf]])
        edges = np.concatenate([[self.plate_inner_m], self.plate_zone_edges_m, [self.plate_outer_m]])
        pts = [[self.plate_inner_m, 0.0]]
        for a, b, t in zip(edges[:-1], edges[1:], self.plate_zone_thickness_m):
            pts += [[a, t], [b, t]]
        pts += [[self.plate_outer_m, 0.0], [self.plate_inner_m, 0.0]]
        return {"facing": fac, "plate": np.array(pts)}


def _classify(mesh: MeshQuad, ri: float, re: float, z_adiabatic: float | None):
    bf = mesh.boundary_facets()
    mid = mesh.p[:, mesh.facets[:, bf]].mean(axis=1)
    tol = 1e-9
    on_friction = (np.abs(mid[1]) < tol) & (mid[0] > ri - tol) & (mid[0] < re + tol)
    on_adiab = np.zeros_like(on_friction) if z_adiabatic is None else np.abs(mid[1] - z_adiabatic) < tol
    conv = ~(on_friction | on_adiab)
    return bf[on_friction], bf[conv], bf[on_adiab]


def build_geometry(params: ThermalParams, radii: FacingRadii, refine: float = 1.0) -> ContactPairGeometry:
    """Meshes of facing and plate; ``refine`` > 1 divides every element size (convergence study)."""
    ri, re = radii.inner_m, radii.outer_m
    pp, mp = params.plate, params.mesh
    r_in, r_out = ri - pp.inner_overhang_m, re + pp.outer_overhang_m
    if r_in <= 0.0:
        raise ValueError("plate.inner_overhang_m: ring inner radius must stay > 0")
    span = r_out - r_in
    edges = r_in + span * np.asarray(pp.zone_edges_fraction)
    thick = np.asarray(pp.zone_thickness_m, dtype=float)
    rbreaks = np.concatenate([[r_in, ri, radii.mean_m, re, r_out], edges])
    r_grid = segment_nodes(rbreaks, mp.radial_size_m / refine)

    first, largest = mp.first_layer_m / refine, mp.max_layer_m / refine
    ratio = mp.growth_ratio ** (1.0 / refine)
    tf = params.facing.thickness_m
    zf = -graded_nodes(tf, first, ratio, largest)[::-1]
    fr = r_grid[(r_grid >= ri - 1e-12) & (r_grid <= re + 1e-12)]
    fmesh = MeshQuad.init_tensor(fr, zf)
    f_fric, f_conv, f_adia = _classify(fmesh, ri, re, -tf)
    facing = BodyMesh(fmesh, f_fric, f_conv, f_adia)

    zp = graded_nodes(float(thick.max()), first, ratio, largest, breaks=thick)
    pmesh = MeshQuad.init_tensor(r_grid, zp)
    cen = pmesh.p[:, pmesh.t].mean(axis=1)
    zone = np.searchsorted(edges, cen[0], side="right")
    outside = cen[1] > thick[zone]
    pmesh = pmesh.remove_elements(np.nonzero(outside)[0])
    p_fric, p_conv, _ = _classify(pmesh, ri, re, None)
    plate = BodyMesh(pmesh, p_fric, p_conv, np.zeros(0, dtype=int))
    return ContactPairGeometry(radii, facing, plate, r_grid, r_in, r_out, edges, thick, tf)
