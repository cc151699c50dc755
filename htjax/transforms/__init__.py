"""The chain of diffeomorphisms of eq. [9]: Φ_T = Ψ ∘ Φ_{M→P̄} ∘ Φ_{S→M} ∘ Φ_{F→S}.

One module per map; each function maps one point (2,) and callers vmap.
"""

from htjax.transforms.forest_to_star import forest_to_star as forest_to_star
from htjax.transforms.sphere_to_point import point_to_unbounded as point_to_unbounded
from htjax.transforms.sphere_to_point import sphere_to_point as sphere_to_point
from htjax.transforms.star_to_sphere import star_to_sphere as star_to_sphere
