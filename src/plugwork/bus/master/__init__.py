"""The master's side: plugwork's own register probe for discovery, the bus poll between
process-data cycles, the SOEM backend, the service tools' SDO transfers, the CiA 402 drive
as a master runs it, and distributed clocks as a master configures and locks them."""
