"""Layer 2: kinematics tools on top of the boom model.

Closed-form inverse kinematics for booms of the thesis' structure, QP differential IK for any
boom (tasks and limits as small classes, stacked by one solver), the vertical-hammer workspace,
and the site description (the grizzly grid and the sequence's poses and settings).
"""

from breaker.kinematics.site import Site, SiteError, default_site, load_site, site_names, sites_dir

__all__ = [
    "Site",
    "SiteError",
    "default_site",
    "load_site",
    "site_names",
    "sites_dir",
]
