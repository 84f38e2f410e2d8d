"""The wire: EtherCAT frames on Ethernet, and the emulator that answers them as a ring of
ESC models does (datagram by datagram, with the real addressing rules)."""
