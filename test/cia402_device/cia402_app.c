/* pbn's CiA 402 test device: the application of a CANopenNode device (CANopenLinux's main with
 * CO_USE_APPLICATION) that behaves as the EPOS4 pbn's master drives, for interoperability tests
 * against a CANopen stack nobody here wrote (docs/canopen.md, "CiA 402 device on CANopenNode").
 *
 * - The CiA 402 state machine driven by the controlword 0x6040 (RPDO or SDO), reported in the
 *   statusword 0x6041; a fault is left only on a rising edge of bit 7 with the cause gone.
 * - Modes 0x6060: 6 homing and 8 cyclic synchronous position (0x6502 says so); another mode is
 *   refused with SDO abort 0x06090030. 0x6061 shows the mode taken.
 * - Homing: methods 37 and 35 (current position: the counter reads the home offset 0x607C where
 *   the motor stands); another method is refused when written to 0x6098. Bit 4 starts it, the
 *   statusword's bits 12 and 10 say attained.
 * - CSP: the target 0x607A, taken by the synchronous RPDO at SYNC, is followed; a target beyond
 *   the software limits 0x607D is clamped (statusword bit 11), a step the motor cannot follow
 *   (more than the following error window 0x6065) faults with EMCY 0x8611.
 * - EMCY on demand: SIGUSR1 raises a device fault, EMCY 0x4210 (excess temperature); the fault
 *   reset clears it (EMCY 0x0000). A heartbeat consumer timeout (0x1016, CANopenNode's EMCY
 *   0x8130) faults the drive, as an EPOS4 does when its master goes silent.
 * - The motor starts where "power-up" left it (1 000 000 x node-ID + 12 345 increments), so that
 *   homing visibly moves the counter to 0.
 * Every change of state is printed ("cia402 node N: ..."); the last line, at exit, is the state
 * the device was left in, which the tests read. */
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "CANopen.h"
#include "CO_application.h"
#include "OD.h"

enum State { kNotReady, kSwitchOnDisabled, kReadyToSwitchOn, kSwitchedOn, kOperationEnabled, kQuickStopActive, kFaultReaction, kFault };
static const char* const kStateName[] = {"not ready to switch on", "switch on disabled", "ready to switch on", "switched on",
                                         "operation enabled", "quick stop active", "fault reaction active", "fault"};

#define EMCY_TEMPERATURE 0x4210u
#define EMCY_FOLLOWING 0x8611u
#define EMCY_HEARTBEAT 0x8130u
#define DEVICE_FAULT_BIT CO_EM_GENERIC_ERROR /* error register bit 0; NMT stays operational (CMakeLists: NMT_CONTROL) */

static struct {
    int node;
    enum State state;
    double pos_inc; /* the motor, in position increments */
    uint16_t controlword;
    int8_t mode;
    int homing, homed, homing_error, limit_active, following_error;
    uint16_t fault_code;
    int faults, homings;
    CO_NMT_internalState_t nmt;
} dev;

static volatile sig_atomic_t fault_requested = 0;
static void on_sigusr1(int sig) {
    (void)sig;
    fault_requested = 1;
}

static void set_state(enum State s, const char* why) {
    if (s == dev.state) return;
    printf("cia402 node %d: %s -> %s (%s, controlword 0x%04X)\n", dev.node, kStateName[dev.state], kStateName[s], why, dev.controlword);
    fflush(stdout);
    dev.state = s;
}

static void fault(CO_t* co, uint16_t code, int send_emcy) {
    if (dev.state == kFault) return;
    dev.fault_code = code;
    ++dev.faults;
    if (send_emcy) CO_errorReport(co->em, DEVICE_FAULT_BIT, code, (uint32_t)dev.pos_inc);
    set_state(kFaultReaction, "fault");
    set_state(kFault, code == EMCY_TEMPERATURE ? "EMCY 0x4210 on demand (SIGUSR1)"
                      : code == EMCY_FOLLOWING ? "EMCY 0x8611 following error"
                                               : "EMCY 0x8130 heartbeat consumer timeout");
}

/* Writes the device refuses, as a drive does: an unsupported mode or homing method, limits whose
 * minimum is not below the maximum. */
static ODR_t write_checked(OD_stream_t* st, const void* buf, OD_size_t count, OD_size_t* written) {
    if (st->index == 0x6060 && count == 1) {
        const int8_t m = *(const int8_t*)buf;
        if (m != 6 && m != 8) return ODR_INVALID_VALUE;
    }
    if (st->index == 0x6098 && count == 1) {
        const int8_t m = *(const int8_t*)buf;
        if (m != 35 && m != 37) return ODR_INVALID_VALUE;
    }
    if (st->index == 0x607D && st->subIndex >= 1 && count == 4) {
        int32_t v;
        memcpy(&v, buf, 4);
        const int32_t lo = st->subIndex == 1 ? v : OD_CIA402.x607D_softwarePositionLimit[0];
        const int32_t hi = st->subIndex == 2 ? v : OD_CIA402.x607D_softwarePositionLimit[1];
        if (lo >= hi) return ODR_INVALID_VALUE;
    }
    return OD_writeOriginal(st, buf, count, written);
}
static OD_extension_t ext_6060 = {.object = NULL, .read = OD_readOriginal, .write = write_checked};
static OD_extension_t ext_6098 = {.object = NULL, .read = OD_readOriginal, .write = write_checked};
static OD_extension_t ext_607D = {.object = NULL, .read = OD_readOriginal, .write = write_checked};

CO_ReturnError_t app_programStart(uint16_t* bitRate, uint8_t* nodeId, uint32_t* errInfo) {
    (void)bitRate;
    (void)nodeId; /* not yet known here: it is taken at the first communication reset */
    (void)errInfo;
    dev.state = kNotReady; /* dev is static: zero until here */
    OD_PERSIST_COMM.x1018_identity.productCode = 0x00000402u;
    OD_PERSIST_COMM.x1018_identity.revisionNumber = 0x00010000u;
    OD_PERSIST_COMM.x1000_deviceType = 0x00020192u; /* CiA 402, servo drive */
    if (OD_extension_init(OD_ENTRY_H6060, &ext_6060) != ODR_OK || OD_extension_init(OD_ENTRY_H6098, &ext_6098) != ODR_OK ||
        OD_extension_init(OD_ENTRY_H607D, &ext_607D) != ODR_OK)
        return CO_ERROR_OD_PARAMETERS;
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_sigusr1;
    sigaction(SIGUSR1, &sa, NULL);
    return CO_ERROR_NO;
}

void app_communicationReset(CO_t* co) {
    if (dev.node != 0) return;
    dev.node = co->NMT != NULL ? co->NMT->nodeId : 0;
    dev.pos_inc = 1000000.0 * dev.node + 12345.0;
    OD_PERSIST_COMM.x1018_identity.serialNumber = (uint32_t)dev.node;
    OD_CIA402.x6064_positionActualValue = (int32_t)dev.pos_inc;
    OD_CIA402.x607A_targetPosition = (int32_t)dev.pos_inc;
    printf("cia402 node %d: up (CiA 402 on CANopenNode), position %d inc, supported modes 0x%08X\n", dev.node,
           OD_CIA402.x6064_positionActualValue, OD_CIA402.x6502_supportedDriveModes);
    fflush(stdout);
}

void app_programEnd(void) {
    printf("cia402 node %d: end: %s, NMT %d, position %d inc, mode %d, heartbeat consumer 0x%08X, %d faults (last EMCY 0x%04X), %d homings\n",
           dev.node, kStateName[dev.state], (int)dev.nmt, OD_CIA402.x6064_positionActualValue, dev.mode,
           OD_PERSIST_COMM.x1016_consumerHeartbeatTime[0], dev.faults, dev.fault_code, dev.homings);
    fflush(stdout);
}

static void apply_controlword(CO_t* co, uint16_t c) {
    const int reset_edge = (c & 0x80) && !(dev.controlword & 0x80);
    const int start_edge = (c & 0x10) && !(dev.controlword & 0x10);
    dev.controlword = c;
    const int shutdown = (c & 0x87) == 0x06, switch_on = (c & 0x8F) == 0x07, enable = (c & 0x8F) == 0x0F,
              disable_voltage = (c & 0x82) == 0x00, quick_stop = (c & 0x86) == 0x02;
    switch (dev.state) {
        case kSwitchOnDisabled:
            if (shutdown) set_state(kReadyToSwitchOn, "shutdown");
            break;
        case kReadyToSwitchOn:
            if (switch_on) set_state(kSwitchedOn, "switch on");
            else if (enable) set_state(kOperationEnabled, "enable operation");
            else if (disable_voltage || quick_stop) set_state(kSwitchOnDisabled, "disable voltage");
            break;
        case kSwitchedOn:
            if (enable) set_state(kOperationEnabled, "enable operation");
            else if (shutdown) set_state(kReadyToSwitchOn, "shutdown");
            else if (disable_voltage || quick_stop) set_state(kSwitchOnDisabled, "disable voltage");
            break;
        case kOperationEnabled:
            if (quick_stop) set_state(kQuickStopActive, "quick stop");
            else if (switch_on) set_state(kSwitchedOn, "disable operation");
            else if (shutdown) set_state(kReadyToSwitchOn, "shutdown");
            else if (disable_voltage) set_state(kSwitchOnDisabled, "disable voltage");
            break;
        case kQuickStopActive:
            if (disable_voltage) set_state(kSwitchOnDisabled, "disable voltage");
            else if (enable) set_state(kOperationEnabled, "enable operation");
            break;
        case kFault:
            if (reset_edge && !CO_isError(co->em, CO_EM_HEARTBEAT_CONSUMER)) {
                CO_errorReset(co->em, DEVICE_FAULT_BIT, 0); /* EMCY 0x0000 */
                dev.fault_code = 0;
                dev.following_error = 0;
                set_state(kSwitchOnDisabled, "fault reset");
            }
            break;
        default: break;
    }
    if (dev.mode == 6 && dev.state == kOperationEnabled && start_edge) {
        dev.homing = 1;
        dev.homed = dev.homing_error = 0;
    }
    if (dev.mode == 6 && !(c & 0x10)) dev.homing = 0;
}

static uint16_t statusword(void) {
    static const uint16_t bits[] = {0x0000, 0x0040, 0x0031, 0x0033, 0x0037, 0x0017, 0x001F, 0x0008};
    uint16_t s = bits[dev.state] | 0x0200; /* remote */
    if (dev.limit_active) s |= 0x0800;
    if (dev.mode == 8) {
        if (dev.state == kOperationEnabled) s |= 0x1000 | 0x0400; /* following the command; the target is reached at once */
        if (dev.following_error) s |= 0x2000;
    } else if (dev.mode == 6) {
        if (dev.homed && !dev.homing) s |= 0x1000 | 0x0400;
        if (dev.homing_error) s |= 0x2000 | 0x0400;
    }
    if (dev.state == kQuickStopActive) s |= 0x0400; /* stood still */
    return s;
}

void app_programAsync(CO_t* co, uint32_t timer1usDiff) {
    (void)timer1usDiff;
    dev.nmt = CO_NMT_getInternalState(co->NMT);
    if (dev.state == kNotReady) set_state(kSwitchOnDisabled, "initialised");
    if (fault_requested) {
        fault_requested = 0;
        fault(co, EMCY_TEMPERATURE, 1);
    }
    const int powered = dev.state == kReadyToSwitchOn || dev.state == kSwitchedOn || dev.state == kOperationEnabled ||
                        dev.state == kQuickStopActive;
    if (powered && CO_isError(co->em, CO_EM_HEARTBEAT_CONSUMER)) fault(co, EMCY_HEARTBEAT, 0); /* CANopenNode sent 0x8130 */
    if (OD_CIA402.x6040_controlword != dev.controlword) apply_controlword(co, OD_CIA402.x6040_controlword);
    if (OD_CIA402.x6060_modesOfOperation != dev.mode) {
        printf("cia402 node %d: mode %d -> %d\n", dev.node, dev.mode, OD_CIA402.x6060_modesOfOperation);
        fflush(stdout);
        dev.mode = OD_CIA402.x6060_modesOfOperation;
        dev.homing = dev.homing_error = 0;
        OD_CIA402.x607A_targetPosition = (int32_t)floor(dev.pos_inc); /* a new mode starts where the motor is */
    }
    if (dev.state == kOperationEnabled && dev.mode == 6 && dev.homing) {
        const int8_t method = OD_CIA402.x6098_homingMethod;
        if (method == 37 || method == 35) {
            printf("cia402 node %d: homing method %d attained: the counter %d -> %d inc\n", dev.node, method,
                   (int32_t)floor(dev.pos_inc), OD_CIA402.x607C_homeOffset);
            fflush(stdout);
            dev.pos_inc = OD_CIA402.x607C_homeOffset;
            dev.homed = 1;
            ++dev.homings;
        } else {
            dev.homing_error = 1;
        }
        dev.homing = 0;
    } else if (dev.state == kOperationEnabled && dev.mode == 8) {
        double target = OD_CIA402.x607A_targetPosition;
        const double lo = OD_CIA402.x607D_softwarePositionLimit[0], hi = OD_CIA402.x607D_softwarePositionLimit[1];
        dev.limit_active = target < lo || target > hi;
        target = target < lo ? lo : target > hi ? hi : target;
        if (fabs(target - dev.pos_inc) > OD_CIA402.x6065_followingErrorWindow) {
            dev.following_error = 1;
            fault(co, EMCY_FOLLOWING, 1);
        } else {
            dev.pos_inc = target;
        }
    }
    OD_CIA402.x6041_statusword = statusword();
    OD_CIA402.x6061_modesOfOperationDisplay = dev.mode;
    OD_CIA402.x6064_positionActualValue = (int32_t)floor(dev.pos_inc);
}

void app_programRt(CO_t* co, uint32_t timer1usDiff) {
    (void)co;
    (void)timer1usDiff;
}
