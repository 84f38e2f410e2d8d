"""The slave side, written from the standards and not from plugwork's master: the ESC model
(registers, SII EEPROM, ports), the CoE SDO server behind its mailbox, the CiA 402 drive
behind a joint module's ESC, the distributed clock, and the virtual ring an assembly makes."""
