"""Joining or starting a Ray cluster for ``train-rllib`` and ``evaluate --backend ray``."""

from __future__ import annotations

__all__ = ["init_ray"]


def init_ray(address: str | None, num_cpus: int | None = None) -> bool:
    """Connect to ``address`` (shipping the project's packages) or start a local Ray; returns
    whether a Ray was started or joined here (and so should be shut down)."""
    import ray

    if ray.is_initialized():
        return False
    kwargs: dict = {"include_dashboard": False, "log_to_driver": False}
    if address:
        import agents
        import baselines
        import hazard_search_env

        kwargs["runtime_env"] = {"py_modules": [hazard_search_env, agents, baselines]}
        ray.init(address=address, **kwargs)
    else:  # a local Ray on the loopback interface only
        ray.init(num_cpus=num_cpus, _node_ip_address="127.0.0.1", **kwargs)
    return True
