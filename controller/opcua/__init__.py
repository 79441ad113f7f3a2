"""The station's OPC UA server for the line (docs/opcua.md): server.py (the asyncua server on its own
thread and event loop, driving the same :class:`controller.hmi.station.Station` as the page),
nodes.py (the address space, after OPC 40100-1 Machine Vision), mapping.py (PackML -> vision
system state), security.py (who may connect: anonymous on loopback only, else the users file)."""
