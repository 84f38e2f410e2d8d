"""plugwork's own process-data layout: what a joint module of plugwork's dialect exchanges
with the master every cycle. The master (bus.soem) and the modelled slaves (bus.esc) both
read it here; neither reaches into the other for it."""

#: process image of a drive, (name, CoE object, data type, bits): outputs (master -> slave)
#: and inputs. REAL is an IEEE float; the controlword's halt bit asks the drive to hold.
REAL, UINT16 = 0x0008, 0x0006
OUTPUTS = (("torque_reference", 0x6071, REAL, 32), ("controlword", 0x6040, UINT16, 16))
INPUTS = (("position", 0x6064, REAL, 32), ("velocity", 0x606C, REAL, 32), ("torque", 0x6077, REAL, 32))
OUTPUT_FORMAT, INPUT_FORMAT = "<fH", "<fff"
CONTROLWORD_HALT = 0x0100  # CiA 402 controlword bit 8
