/* The object dictionary of pbn's CiA 402 test device (test/cia402_device, built on CANopenNode):
 * CANopenNode's DS301 example dictionary (CANopenNode/example/OD.h, included
 * unchanged, so its communication objects keep their indices in the list) followed by the drive
 * profile objects an EPOS4 has and pbn's master configures, with their CiA 402 data types and
 * access rights. OD.c builds the one list CANopenNode reads from both. */
#ifndef PBN_CIA402_OD_H
#define PBN_CIA402_OD_H

#include "301/CO_ODinterface.h"
#include "example/OD.h" /* CANopenNode/example, through the include path */

typedef struct {
    uint16_t x6040_controlword;                /* UNSIGNED16 rw, RPDO */
    uint16_t x6041_statusword;                 /* UNSIGNED16 ro, TPDO */
    int8_t x6060_modesOfOperation;             /* INTEGER8 rw, RPDO */
    int8_t x6061_modesOfOperationDisplay;      /* INTEGER8 ro, TPDO */
    int32_t x6064_positionActualValue;         /* INTEGER32 ro, TPDO [inc] */
    uint32_t x6065_followingErrorWindow;       /* UNSIGNED32 rw [inc] */
    int32_t x607A_targetPosition;              /* INTEGER32 rw, RPDO [inc] */
    int32_t x607C_homeOffset;                  /* INTEGER32 rw [inc] */
    uint8_t x607D_softwarePositionLimit_sub0;  /* ARRAY of INTEGER32: 1 min, 2 max [inc] */
    int32_t x607D_softwarePositionLimit[2];
    uint32_t x6081_profileVelocity;            /* UNSIGNED32 rw [rpm] */
    uint32_t x6083_profileAcceleration;        /* UNSIGNED32 rw [rpm/s] */
    uint32_t x6084_profileDeceleration;        /* UNSIGNED32 rw [rpm/s] */
    uint32_t x6085_quickStopDeceleration;      /* UNSIGNED32 rw [rpm/s] */
    int8_t x6098_homingMethod;                 /* INTEGER8 rw */
    uint8_t x6099_homingSpeeds_sub0;           /* ARRAY of UNSIGNED32: 1 switch search, 2 zero search [rpm] */
    uint32_t x6099_homingSpeeds[2];
    uint32_t x609A_homingAcceleration;         /* UNSIGNED32 rw [rpm/s] */
    struct {
        uint8_t highestSub_indexSupported;
        uint8_t interpolationTimePeriodValue;  /* UNSIGNED8 rw */
        int8_t interpolationTimeIndex;         /* INTEGER8 rw (-3: ms) */
    } x60C2_interpolationTimePeriod;
    uint32_t x6502_supportedDriveModes;        /* UNSIGNED32 ro */
} OD_CIA402_t;

extern OD_CIA402_t OD_CIA402;

#define OD_ENTRY_H6060 OD_find(OD, 0x6060)
#define OD_ENTRY_H607D OD_find(OD, 0x607D)
#define OD_ENTRY_H6098 OD_find(OD, 0x6098)

#endif /* PBN_CIA402_OD_H */
