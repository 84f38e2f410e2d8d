"""What the standards (ETG.1000 and ETG.2010 for the ESC and its EEPROM, CiA 301 and 402 for
the CoE dictionary and the drive profile, ETG.1020 for synchronisation) and plugwork's own
process-data dialect define: plain data and pure functions that both sides of the wire read,
so that neither the master nor the emulated devices reach into the other."""
