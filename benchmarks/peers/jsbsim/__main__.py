"""``python -m benchmarks.peers.jsbsim``: regenerate the JSBSim aircraft file from rlvsim's vehicle data."""

from benchmarks.peers.jsbsim.aircraft_xml import write_aircraft

print(write_aircraft())
