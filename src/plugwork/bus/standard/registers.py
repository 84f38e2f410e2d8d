"""ESC register addresses and bit layouts (ETG.1000 / ESC datasheets) used by plugwork."""

TYPE = 0x0000
REVISION = 0x0001
BUILD = 0x0002
FMMU_COUNT = 0x0004
SM_COUNT = 0x0005
RAM_SIZE = 0x0006
PORT_DESCRIPTOR = 0x0007
FEATURES = 0x0008
STATION_ADDRESS = 0x0010
STATION_ALIAS = 0x0012
DL_CONTROL = 0x0100
DL_STATUS = 0x0110
AL_CONTROL = 0x0120
AL_STATUS = 0x0130
AL_STATUS_CODE = 0x0134
WATCHDOG_DIVIDER = 0x0400
WATCHDOG_TIME_PD = 0x0420  # process-data watchdog, in units of the divider
WATCHDOG_STATUS_PD = 0x0440  # bit 0: 1 while the process-data watchdog has not run out
EEPROM_CONFIG = 0x0500
EEPROM_CONTROL = 0x0502
EEPROM_ADDRESS = 0x0504
EEPROM_DATA = 0x0508

# distributed clocks (ETG.1000.4 §6.8, ESC datasheets)
DC_RECEIVE_TIME = 0x0900  # port 0..3, 32 bits each, latched by a write to 0x0900
DC_SYSTEM_TIME = 0x0910  # 64 bits; a write is compared with the local copy (the time control loop)
DC_RECEIVE_TIME_PU = 0x0918  # 64 bits: the frame at the processing unit, latched with the ports
DC_SYSTEM_TIME_OFFSET = 0x0920  # 64 bits
DC_SYSTEM_TIME_DELAY = 0x0928  # 32 bits
DC_SYSTEM_TIME_DIFFERENCE = 0x092C  # 32 bits: bit 31 set when the local copy is smaller
DC_SPEED_COUNTER_START = 0x0930  # 16 bits: a write resets the time control loop
DC_ACTIVATION = 0x0981  # bit 0 cyclic operation, bit 1 SYNC0, bit 2 SYNC1
DC_START_TIME = 0x0990  # 64 bits: written, the first SYNC0; read, the next one
DC_SYNC0_CYCLE = 0x09A0  # 32 bits, ns
DC_SUPPORTED = 0x0004  # FEATURES bit 2

FMMU0 = 0x0600
SM0 = 0x0800
PROCESS_RAM = 0x1000
REGISTER_SPACE = 0x2000  # registers, then 4 KiB of process RAM

# the mailbox of a CoE slave: SM0 master -> slave, SM1 slave -> master (ETG.1000.4)
MAILBOX_OUT, MAILBOX_IN, MAILBOX_SIZE = 0x1000, 0x1080, 128
SM_LENGTH = 8  # each sync manager: start, length, control, status, activate, PDI control
SM_STATUS, SM_ACTIVATE, SM_PDI_CONTROL = 5, 6, 7
SM_MAILBOX_FULL = 0x08  # status bit 3
SM_REPEAT = 0x02  # activate bit 1: repeat request; PDI control bit 1: repeat acknowledge
SM0_MAILBOX_CONTROL, SM1_MAILBOX_CONTROL = 0x26, 0x22  # mailbox mode, written / read by the master
MAILBOX_PROTOCOL_COE = 0x0004
COE_DETAILS_SDO, COE_DETAILS_PDO_ASSIGN, COE_DETAILS_PDO_CONFIG = 0x01, 0x04, 0x08  # SII general category
COE_DETAILS_COMPLETE_ACCESS = 0x20

# process image of a joint module: outputs through SM2, inputs through SM3
SM2_OUTPUTS = 0x1100
SM3_INPUTS = 0x1180

# SII EEPROM word addresses
SII_ALIAS = 0x04
SII_CHECKSUM = 0x07
SII_VENDOR_ID = 0x08
SII_PRODUCT_CODE = 0x0A
SII_REVISION = 0x0C
SII_SERIAL = 0x0E
SII_STD_RX_MAILBOX = 0x18  # offset, size; then 0x1A, 0x1B the tx mailbox; 0x1C the protocols
SII_STD_TX_MAILBOX = 0x1A
SII_MAILBOX_PROTOCOL = 0x1C
SII_SIZE = 0x3E
SII_VERSION = 0x3F
SII_FIRST_CATEGORY = 0x40

CAT_STRINGS = 10
CAT_GENERAL = 30
CAT_FMMU = 40
CAT_SM = 41
CAT_TXPDO = 50
CAT_RXPDO = 51
CAT_END = 0xFFFF

EEPROM_CMD_READ = 0x0100
EEPROM_BUSY = 0x8000
EEPROM_ERRORS = 0x2000  # missing acknowledge: the EEPROM did not answer

AL_INIT, AL_PREOP, AL_BOOT, AL_SAFEOP, AL_OP = 1, 2, 3, 4, 8
AL_ERROR = 0x10  # AL status: error indication
AL_ACKNOWLEDGE = 0x10  # AL control: the master acknowledges the error indication
SYNC_MANAGER_WATCHDOG = 0x001B  # AL status code

#: Order in which an ESC passes a frame on after its processing unit (port 0 comes last).
PROCESSING_ORDER = (3, 1, 2)
_CYCLE = (0, 3, 1, 2)


def next_port(port: int) -> int:
    """The port a frame goes to after the one it came in on (or was looped back at)."""
    return _CYCLE[(_CYCLE.index(port) + 1) % 4]


def dl_status(implemented: tuple[int, ...], connected: set[int]) -> int:
    """Register 0x0110 of an ESC whose ports in `connected` have a live partner.

    Bit 0 PDI operational; bits 4-7 physical link on ports 0-3; for port p bit 8+2p is
    "loop closed" and bit 9+2p "communication established".
    """
    value = 0x0001
    for p in range(4):
        if p in connected and p in implemented:
            value |= (1 << (4 + p)) | (1 << (9 + 2 * p))
        else:
            value |= 1 << (8 + 2 * p)
    return value


def open_ports(dl: int) -> tuple[int, ...]:
    """Ports whose loop is open and whose communication is established."""
    return tuple(p for p in range(4) if not dl & (1 << (8 + 2 * p)) and dl & (1 << (9 + 2 * p)))


def implemented_ports(descriptor: int) -> tuple[int, ...]:
    """Register 0x0007: two bits per port, 00 = not implemented."""
    return tuple(p for p in range(4) if (descriptor >> (2 * p)) & 0b11)
