/* The object dictionary of pbn's CiA 402 test device: CANopenNode's DS301 example dictionary
 * (included as it is, under another name) with the drive profile objects appended, in one list
 * sorted by index (CANopenNode's OD_find is a binary search). The example's entries keep their
 * positions, so the OD_ENTRY_H1xxx macros CANopenLinux's main uses stay right. */
#define OD_DEFINITION
#include "301/CO_ODinterface.h"
#include "OD.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define OD ds301_OD
#include "example/OD.c"
#undef OD

OD_CIA402_t OD_CIA402 = {
    .x6065_followingErrorWindow = 2000,
    .x607D_softwarePositionLimit_sub0 = 2,
    .x607D_softwarePositionLimit = {-2147483647 - 1, 2147483647},
    .x6081_profileVelocity = 1000,
    .x6083_profileAcceleration = 10000,
    .x6084_profileDeceleration = 10000,
    .x6085_quickStopDeceleration = 10000,
    .x6099_homingSpeeds_sub0 = 2,
    .x6099_homingSpeeds = {100, 10},
    .x609A_homingAcceleration = 1000,
    .x60C2_interpolationTimePeriod = {.highestSub_indexSupported = 2, .interpolationTimePeriodValue = 1, .interpolationTimeIndex = -3},
    /* bit 5 homing, bit 7 cyclic synchronous position (CiA 402-2); no profile position here */
    .x6502_supportedDriveModes = (1u << 5) | (1u << 7),
};

#define VAR(name, field, attr) \
    static OD_obj_var_t name = {.dataOrig = &OD_CIA402.field, .attribute = (attr), .dataLength = sizeof(OD_CIA402.field)}
VAR(o_6040, x6040_controlword, ODA_SDO_RW | ODA_RPDO | ODA_MB);
VAR(o_6041, x6041_statusword, ODA_SDO_R | ODA_TPDO | ODA_MB);
VAR(o_6060, x6060_modesOfOperation, ODA_SDO_RW | ODA_RPDO);
VAR(o_6061, x6061_modesOfOperationDisplay, ODA_SDO_R | ODA_TPDO);
VAR(o_6064, x6064_positionActualValue, ODA_SDO_R | ODA_TPDO | ODA_MB);
VAR(o_6065, x6065_followingErrorWindow, ODA_SDO_RW | ODA_MB);
VAR(o_607A, x607A_targetPosition, ODA_SDO_RW | ODA_RPDO | ODA_MB);
VAR(o_607C, x607C_homeOffset, ODA_SDO_RW | ODA_MB);
VAR(o_6081, x6081_profileVelocity, ODA_SDO_RW | ODA_MB);
VAR(o_6083, x6083_profileAcceleration, ODA_SDO_RW | ODA_MB);
VAR(o_6084, x6084_profileDeceleration, ODA_SDO_RW | ODA_MB);
VAR(o_6085, x6085_quickStopDeceleration, ODA_SDO_RW | ODA_MB);
VAR(o_6098, x6098_homingMethod, ODA_SDO_RW);
VAR(o_609A, x609A_homingAcceleration, ODA_SDO_RW | ODA_MB);
VAR(o_6502, x6502_supportedDriveModes, ODA_SDO_R | ODA_MB);
#undef VAR

static OD_obj_array_t o_607D = {.dataOrig0 = &OD_CIA402.x607D_softwarePositionLimit_sub0,
                                .dataOrig = &OD_CIA402.x607D_softwarePositionLimit[0],
                                .attribute0 = ODA_SDO_R,
                                .attribute = ODA_SDO_RW | ODA_MB,
                                .dataElementLength = 4,
                                .dataElementSizeof = sizeof(int32_t)};
static OD_obj_array_t o_6099 = {.dataOrig0 = &OD_CIA402.x6099_homingSpeeds_sub0,
                                .dataOrig = &OD_CIA402.x6099_homingSpeeds[0],
                                .attribute0 = ODA_SDO_R,
                                .attribute = ODA_SDO_RW | ODA_MB,
                                .dataElementLength = 4,
                                .dataElementSizeof = sizeof(uint32_t)};
static OD_obj_record_t o_60C2[3] = {
    {.dataOrig = &OD_CIA402.x60C2_interpolationTimePeriod.highestSub_indexSupported, .subIndex = 0, .attribute = ODA_SDO_R, .dataLength = 1},
    {.dataOrig = &OD_CIA402.x60C2_interpolationTimePeriod.interpolationTimePeriodValue, .subIndex = 1, .attribute = ODA_SDO_RW, .dataLength = 1},
    {.dataOrig = &OD_CIA402.x60C2_interpolationTimePeriod.interpolationTimeIndex, .subIndex = 2, .attribute = ODA_SDO_RW, .dataLength = 1},
};

static const OD_entry_t cia402_entries[] = {
    {0x6040, 0x01, ODT_VAR, &o_6040, NULL}, {0x6041, 0x01, ODT_VAR, &o_6041, NULL}, {0x6060, 0x01, ODT_VAR, &o_6060, NULL},
    {0x6061, 0x01, ODT_VAR, &o_6061, NULL}, {0x6064, 0x01, ODT_VAR, &o_6064, NULL}, {0x6065, 0x01, ODT_VAR, &o_6065, NULL},
    {0x607A, 0x01, ODT_VAR, &o_607A, NULL}, {0x607C, 0x01, ODT_VAR, &o_607C, NULL}, {0x607D, 0x03, ODT_ARR, &o_607D, NULL},
    {0x6081, 0x01, ODT_VAR, &o_6081, NULL}, {0x6083, 0x01, ODT_VAR, &o_6083, NULL}, {0x6084, 0x01, ODT_VAR, &o_6084, NULL},
    {0x6085, 0x01, ODT_VAR, &o_6085, NULL}, {0x6098, 0x01, ODT_VAR, &o_6098, NULL}, {0x6099, 0x03, ODT_ARR, &o_6099, NULL},
    {0x609A, 0x01, ODT_VAR, &o_609A, NULL}, {0x60C2, 0x03, ODT_REC, &o_60C2, NULL}, {0x6502, 0x01, ODT_VAR, &o_6502, NULL},
};
#define N_CIA402 (sizeof(cia402_entries) / sizeof(cia402_entries[0]))

static OD_entry_t merged_list[64];
static OD_t merged = {0, merged_list};
OD_t* OD = &merged;

/* Before main(): the example's entries (all below 0x2000), then the profile's, then the blank. */
__attribute__((constructor)) static void merge_od(void) {
    const uint16_t n = ds301_OD->size;
    if (n + N_CIA402 + 1 > sizeof(merged_list) / sizeof(merged_list[0]) || ds301_OD->list[n - 1].index >= 0x6040) {
        fprintf(stderr, "cia402 device: the object dictionary does not fit\n");
        exit(1);
    }
    memcpy(merged_list, ds301_OD->list, n * sizeof(OD_entry_t));
    memcpy(&merged_list[n], cia402_entries, sizeof(cia402_entries));
    memset(&merged_list[n + N_CIA402], 0, sizeof(OD_entry_t));
    merged.size = (uint16_t)(n + N_CIA402);
}
