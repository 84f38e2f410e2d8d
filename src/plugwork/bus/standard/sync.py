"""The sync manager parameter objects (ETG.1020, 0x1C32 for the outputs, 0x1C33 for the
inputs): which synchronisation a slave offers and which it runs, as a master writes and a
slave's application answers them."""

# the output (SM2) and input (SM3) sync manager parameters, and their subindices
SM_OUTPUT_PARAMETER, SM_INPUT_PARAMETER = 0x1C32, 0x1C33
SYNC_MODE, CYCLE_TIME, SYNC_MODES_SUPPORTED, MIN_CYCLE_TIME = 1, 2, 4, 5
#: sync modes (subindex 1)
FREE_RUN, SM_SYNCHRONOUS, DC_SYNC0 = 0, 1, 2
SUPPORTS_SYNC0 = 0x0004  # 0x1C32:04 bits 2-3 = 01: DC SYNC0
