"""The one-machine fleet demo (``uavfleet demo``) and its mission report.

Not flight code: it supervises mock vehicles, daemons and agents as processes and draws figures,
so it may use everything. ``onboard`` keeps what runs on a vehicle.
"""
