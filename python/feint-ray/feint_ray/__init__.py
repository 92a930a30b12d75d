"""feint-ray: run a feint experiment's training runs as Ray tasks (see `feint_ray.driver`)."""

from feint_ray.driver import main

__all__ = ["main"]
