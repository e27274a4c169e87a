/*
 * Emulator of Kinova's Gen2 USB command layer for the yoeo-robot driver tests.
 *
 * Exports the SDK functions the kinova_usb backend calls, with the same names, the same
 * C ABI and the same struct layouts as KinovaTypes.h (every member 4 bytes, enums as int),
 * so the Python ctypes layer is exercised exactly as against USBCommandLayerUbuntu.so.
 * Behaviour: a 10 ms control loop takes one point per tick from a 2000-point FIFO
 * (ANGULAR_VELOCITY points drive the joints for that tick; an empty FIFO means zero
 * velocity), GetAngularVelocity reports half the true speed like the firmware, fingers
 * move toward position targets or at streamed finger speeds.
 *
 * Joint torques (GetAngularForce, N m): each actuator reports a load the test sets
 * (EmuSetTorque: gravity, a payload) plus, on a blocked joint (EmuBlockJoint), a spring
 * torque that grows with the commanded motion the joint could not make: the joint stays
 * where it was blocked (true speed 0) while the velocity it is commanded integrates into a
 * lag, and the torque is load + stiffness * lag, the way a position servo on the integral of
 * the velocity command strains against an obstacle. Not modelled: the torque of
 * accelerating the links, friction, and what the firmware does with its set-point after a
 * stop (the lag stays until the joint is unblocked).
 *
 * GetAngularForceGravityFree reports the same less the share the test names as gravity
 * (EmuSetGravity: what the firmware's gravity model takes out; 0 by default).
 *
 * Extra functions prefixed Emu* let the tests read and steer the emulated arm: received
 * points, FIFO depth, the call sequence, injected failures, a manual clock, struct sizes.
 *
 * Build: cc -shared -fPIC -O1 -o libkinova_emulator.so kinova_emulator.c -lm
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#define NO_ERROR_KINOVA 1
#define ERROR_JACO_CONNECTION 1007
#define ERROR_NO_DEVICE_FOUND 1015
#define ERROR_OPERATION_INCOMPLETED 1016
#define ERROR_FUNCTION_NOT_ACCESSIBLE 1021
#define ERROR_INVALID_PARAM 2100
#define ERROR_API_NOT_INITIALIZED 2101

#define MAX_KINOVA_DEVICE 20
#define SERIAL_LENGTH 20
#define FIFO_SIZE 2000
#define HISTORY 16384
#define CALL_LOG 65536
#define TICK_S 0.01
#define FINGER_SPEED 3000.0f /* finger units per second in position mode */
#define FINGER_MAX 6800.0f
#define HOME_SPEED 20.0f /* deg/s while homing */

enum { ANGULAR_POSITION = 2, ANGULAR_VELOCITY = 8 };
enum { HAND_NOMOVEMENT = 0, POSITION_MODE = 1, VELOCITY_MODE = 2 };

typedef struct { float Actuator1, Actuator2, Actuator3, Actuator4, Actuator5, Actuator6, Actuator7; } AngularInfo;
typedef struct { float X, Y, Z, ThetaX, ThetaY, ThetaZ; } CartesianInfo;
typedef struct { float Finger1, Finger2, Finger3; } FingersPosition;
typedef struct { AngularInfo Actuators; FingersPosition Fingers; } AngularPosition;
typedef struct {
    float speedParameter1, speedParameter2, speedParameter3;
    float forceParameter1, forceParameter2, forceParameter3;
    float accelerationParameter1, accelerationParameter2, accelerationParameter3;
} Limitation;
typedef struct {
    int Type; /* POSITION_TYPE */
    float Delay;
    CartesianInfo CartesianPosition;
    AngularInfo Actuators;
    int HandMode; /* HAND_MODE */
    FingersPosition Fingers;
} UserPosition;
typedef struct {
    UserPosition Position;
    int LimitationsActive;
    int SynchroType;
    Limitation Limitations;
} TrajectoryPoint;
typedef struct { unsigned int TrajectoryCount; float UsedPercentage; unsigned int MaxSize; } TrajectoryFIFO;
typedef struct {
    char SerialNumber[SERIAL_LENGTH];
    char Model[SERIAL_LENGTH];
    int VersionMajor, VersionMinor, VersionRelease;
    int DeviceType;
    int DeviceID;
} KinovaDevice;

static struct {
    int initialized, control_started, angular_control, active_device;
    int ndevices;
    KinovaDevice devices[MAX_KINOVA_DEVICE];
    float q[7], qd[7], fingers[3], finger_rate[3], finger_target[3];
    float finger_object; /* fingers stop here (contact); FINGER_MAX when nothing */
    int hold_active;
    float hold[7];
    int homing;
    float home[7];
    float load_nm[7];          /* torque reported on every joint [N m] */
    float gravity_nm[7];       /* the share of it GetAngularForceGravityFree takes out */
    long gravity_free_reads;
    int blocked[7];            /* 1: the joint cannot move */
    float stiffness_nm_deg[7]; /* blocked joint: torque per degree of lag [N m/deg] */
    float lag_deg[7];          /* blocked joint: commanded motion not made [deg] */
    long force_reads;
    TrajectoryPoint fifo[FIFO_SIZE];
    int head, count;
    long received, erased, sends_before_disconnect;
    int disconnected;
    TrajectoryPoint history[HISTORY];
    int manual_clock;
    double manual_t, next_tick;
    char fail_name[64];
    int fail_code, fail_count;
    char call_log[CALL_LOG];
    size_t call_len;
} emu;

static double now_s(void) {
    if (emu.manual_clock) return emu.manual_t;
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static float *joint(AngularInfo *a, int i) { return &a->Actuator1 + i; }
static float *finger(FingersPosition *f, int i) { return &f->Finger1 + i; }

static void log_call(const char *name) {
    size_t len = strlen(name);
    if (emu.call_len + len + 2 < CALL_LOG) {
        memcpy(emu.call_log + emu.call_len, name, len);
        emu.call_len += len;
        emu.call_log[emu.call_len++] = ';';
        emu.call_log[emu.call_len] = '\0';
    }
}

/* an injected failure for this function, 0 when none */
static int injected(const char *name) {
    if (emu.fail_count > 0 && strcmp(emu.fail_name, name) == 0) {
        emu.fail_count--;
        return emu.fail_code;
    }
    return 0;
}

/* what the joint really does this tick: 0 on a blocked joint */
static float true_speed(int i) { return emu.blocked[i] ? 0.0f : emu.qd[i]; }

static void tick(void) {
    for (int i = 0; i < 7; i++) {
        if (emu.blocked[i]) {
            emu.lag_deg[i] += emu.qd[i] * (float)TICK_S;
            continue;
        }
        if (emu.homing) {
            float d = emu.home[i] - emu.q[i];
            float step = HOME_SPEED * (float)TICK_S;
            emu.qd[i] = fabsf(d) <= step ? d / (float)TICK_S : (d > 0 ? HOME_SPEED : -HOME_SPEED);
        } else if (emu.hold_active) {
            emu.qd[i] = 0.0f;
            emu.q[i] = emu.hold[i];
        }
        emu.q[i] += emu.qd[i] * (float)TICK_S;
    }
    if (emu.homing) {
        int done = 1;
        for (int i = 0; i < 7; i++) done &= fabsf(emu.home[i] - emu.q[i]) < 1e-3f;
        if (done) {
            emu.homing = 0;
            memset(emu.qd, 0, sizeof emu.qd);
        }
    }
    for (int i = 0; i < 3; i++) {
        float f = emu.fingers[i];
        if (emu.finger_rate[i] != 0.0f) {
            f += emu.finger_rate[i] * (float)TICK_S;
        } else {
            float d = emu.finger_target[i] - f, step = FINGER_SPEED * (float)TICK_S;
            f += d > step ? step : (d < -step ? -step : d);
        }
        if (f < 0.0f) f = 0.0f;
        if (f > emu.finger_object) f = emu.finger_object;
        emu.fingers[i] = f;
        /* after a velocity command the fingers hold where it left them (a tick with no new
           command must not send them back to an older position target) */
        if (emu.finger_rate[i] != 0.0f) emu.finger_target[i] = f;
    }
    /* the point for the next tick */
    memset(emu.finger_rate, 0, sizeof emu.finger_rate);
    if (emu.count == 0) {
        if (!emu.homing) memset(emu.qd, 0, sizeof emu.qd);
        return;
    }
    TrajectoryPoint p = emu.fifo[emu.head];
    emu.head = (emu.head + 1) % FIFO_SIZE;
    emu.count--;
    if (p.Position.Type == ANGULAR_VELOCITY) {
        emu.hold_active = 0;
        for (int i = 0; i < 7; i++) emu.qd[i] = *joint(&p.Position.Actuators, i);
        if (p.Position.HandMode == VELOCITY_MODE)
            for (int i = 0; i < 3; i++) emu.finger_rate[i] = *finger(&p.Position.Fingers, i);
    } else if (p.Position.Type == ANGULAR_POSITION) {
        emu.hold_active = 1;
        for (int i = 0; i < 7; i++) emu.hold[i] = *joint(&p.Position.Actuators, i);
        if (p.Position.HandMode == POSITION_MODE)
            for (int i = 0; i < 3; i++) emu.finger_target[i] = *finger(&p.Position.Fingers, i);
    }
}

static void advance(void) {
    double t = now_s();
    while (emu.next_tick <= t + 1e-12) {
        tick();
        emu.next_tick += TICK_S;
    }
}

static int link_state(const char *name) {
    int code = injected(name);
    if (code) return code;
    if (emu.disconnected) return ERROR_JACO_CONNECTION;
    if (!emu.initialized) return ERROR_API_NOT_INITIALIZED;
    return NO_ERROR_KINOVA;
}

/* ---------------------------------------------------------------- emulator control */
void EmuReset(void) {
    memset(&emu, 0, sizeof emu);
    emu.ndevices = 1;
    strcpy(emu.devices[0].SerialNumber, "PJ00900006161920");
    strcpy(emu.devices[0].Model, "JACO2 6DOF-S");
    emu.devices[0].DeviceID = 1;
    emu.active_device = -1;
    emu.sends_before_disconnect = -1;
    emu.finger_object = FINGER_MAX;
    const float home[6] = {275.0f, 167.5f, 57.5f, 241.0f, 82.7f, 75.5f};
    for (int i = 0; i < 6; i++) emu.q[i] = emu.home[i] = home[i];
    emu.next_tick = now_s() + TICK_S;
}

__attribute__((constructor)) static void emu_init(void) { EmuReset(); }

void EmuSetManualClock(int on) {
    emu.manual_t = now_s();
    emu.manual_clock = on;
    emu.next_tick = now_s() + TICK_S;
}
void EmuAdvance(double seconds) {
    emu.manual_t += seconds;
    advance();
}
void EmuSetDevices(int n, const char *serials) {
    /* serials separated by ';' */
    emu.ndevices = 0;
    const char *s = serials;
    while (n-- > 0 && s && *s && emu.ndevices < MAX_KINOVA_DEVICE) {
        const char *end = strchr(s, ';');
        size_t len = end ? (size_t)(end - s) : strlen(s);
        if (len >= SERIAL_LENGTH) len = SERIAL_LENGTH - 1;
        KinovaDevice *d = &emu.devices[emu.ndevices];
        memset(d, 0, sizeof *d);
        memcpy(d->SerialNumber, s, len);
        strcpy(d->Model, "JACO2 6DOF-S");
        d->DeviceID = ++emu.ndevices;
        s = end ? end + 1 : NULL;
    }
}
void EmuSetAngles(const float *deg, int n) {
    for (int i = 0; i < n && i < 7; i++) emu.q[i] = deg[i];
}
void EmuGetTrueAngles(float *deg) { advance(); memcpy(deg, emu.q, sizeof emu.q); }
void EmuGetTrueVelocity(float *deg_s) {
    advance();
    for (int i = 0; i < 7; i++) deg_s[i] = true_speed(i);
}
void EmuSetTorque(const float *nm, int n) {
    for (int i = 0; i < n && i < 7; i++) emu.load_nm[i] = nm[i];
}
/* actuator 1..7; stiffness > 0 blocks the joint where it is now, 0 frees it (the lag goes) */
void EmuBlockJoint(int actuator, float stiffness_nm_per_deg) {
    if (actuator < 1 || actuator > 7) return;
    int i = actuator - 1;
    advance();
    emu.blocked[i] = stiffness_nm_per_deg > 0.0f;
    emu.stiffness_nm_deg[i] = stiffness_nm_per_deg;
    emu.lag_deg[i] = 0.0f;
}
float EmuLagDeg(int actuator) {
    if (actuator < 1 || actuator > 7) return 0.0f;
    advance();
    return emu.lag_deg[actuator - 1];
}
long EmuForceReads(void) { return emu.force_reads; }
long EmuGravityFreeReads(void) { return emu.gravity_free_reads; }
void EmuSetGravity(const float *nm, int n) {
    for (int i = 0; i < n && i < 7; i++) emu.gravity_nm[i] = nm[i];
}
void EmuSetFingerObject(float units) { emu.finger_object = units; }
void EmuFailNext(const char *name, int code, int count) {
    strncpy(emu.fail_name, name, sizeof emu.fail_name - 1);
    emu.fail_code = code;
    emu.fail_count = count;
}
void EmuDisconnectAfterSends(long n) { emu.sends_before_disconnect = n; }
long EmuReceivedCount(void) { return emu.received; }
long EmuEraseCount(void) { return emu.erased; }
int EmuFifoDepth(void) { advance(); return emu.count; }
int EmuControlStarted(void) { return emu.control_started; }
int EmuGetPoint(long index, TrajectoryPoint *out) {
    if (index < 0 || index >= emu.received || emu.received - index > HISTORY) return 0;
    *out = emu.history[index % HISTORY];
    return 1;
}
void EmuGetCallLog(char *buf, int len) {
    strncpy(buf, emu.call_log, (size_t)len - 1);
    buf[len - 1] = '\0';
}
void EmuClearCallLog(void) { emu.call_len = 0; emu.call_log[0] = '\0'; }
int EmuSizeof(const char *name) {
    if (!strcmp(name, "AngularInfo")) return sizeof(AngularInfo);
    if (!strcmp(name, "CartesianInfo")) return sizeof(CartesianInfo);
    if (!strcmp(name, "FingersPosition")) return sizeof(FingersPosition);
    if (!strcmp(name, "AngularPosition")) return sizeof(AngularPosition);
    if (!strcmp(name, "Limitation")) return sizeof(Limitation);
    if (!strcmp(name, "UserPosition")) return sizeof(UserPosition);
    if (!strcmp(name, "TrajectoryPoint")) return sizeof(TrajectoryPoint);
    if (!strcmp(name, "TrajectoryFIFO")) return sizeof(TrajectoryFIFO);
    if (!strcmp(name, "KinovaDevice")) return sizeof(KinovaDevice);
    return -1;
}
int EmuOffsetof(const char *name) {
    if (!strcmp(name, "UserPosition.Actuators")) return offsetof(UserPosition, Actuators);
    if (!strcmp(name, "UserPosition.HandMode")) return offsetof(UserPosition, HandMode);
    if (!strcmp(name, "UserPosition.Fingers")) return offsetof(UserPosition, Fingers);
    if (!strcmp(name, "TrajectoryPoint.LimitationsActive")) return offsetof(TrajectoryPoint, LimitationsActive);
    if (!strcmp(name, "TrajectoryPoint.Limitations")) return offsetof(TrajectoryPoint, Limitations);
    if (!strcmp(name, "KinovaDevice.DeviceID")) return offsetof(KinovaDevice, DeviceID);
    return -1;
}

/* ---------------------------------------------------------------- the SDK's functions */
int InitAPI(void) {
    log_call("InitAPI");
    int code = injected("InitAPI");
    if (code) return code;
    emu.initialized = 1;
    emu.disconnected = 0;
    emu.next_tick = now_s() + TICK_S;
    return NO_ERROR_KINOVA;
}

int CloseAPI(void) {
    log_call("CloseAPI");
    int code = injected("CloseAPI");
    if (code) return code;
    emu.initialized = 0;
    emu.control_started = 0;
    emu.active_device = -1;
    return NO_ERROR_KINOVA;
}

int GetDevices(KinovaDevice devices[MAX_KINOVA_DEVICE], int *result) {
    log_call("GetDevices");
    *result = link_state("GetDevices");
    if (*result != NO_ERROR_KINOVA) return 0;
    for (int i = 0; i < emu.ndevices; i++) devices[i] = emu.devices[i];
    return emu.ndevices;
}

int SetActiveDevice(KinovaDevice device) {
    log_call("SetActiveDevice");
    int code = link_state("SetActiveDevice");
    if (code != NO_ERROR_KINOVA) return code;
    for (int i = 0; i < emu.ndevices; i++) {
        if (strncmp(emu.devices[i].SerialNumber, device.SerialNumber, SERIAL_LENGTH) == 0) {
            emu.active_device = i;
            return NO_ERROR_KINOVA;
        }
    }
    return ERROR_NO_DEVICE_FOUND;
}

static int require_device(const char *name) {
    int code = link_state(name);
    if (code != NO_ERROR_KINOVA) return code;
    if (emu.active_device < 0) return ERROR_NO_DEVICE_FOUND;
    advance();
    return NO_ERROR_KINOVA;
}

int GetAngularPosition(AngularPosition *out) {
    int code = require_device("GetAngularPosition");
    if (code != NO_ERROR_KINOVA) return code;
    memset(out, 0, sizeof *out);
    for (int i = 0; i < 7; i++) *joint(&out->Actuators, i) = emu.q[i];
    for (int i = 0; i < 3; i++) *finger(&out->Fingers, i) = emu.fingers[i];
    return NO_ERROR_KINOVA;
}

int GetAngularVelocity(AngularPosition *out) {
    int code = require_device("GetAngularVelocity");
    if (code != NO_ERROR_KINOVA) return code;
    memset(out, 0, sizeof *out);
    /* the firmware reports half the true joint speed */
    for (int i = 0; i < 7; i++) *joint(&out->Actuators, i) = 0.5f * true_speed(i);
    return NO_ERROR_KINOVA;
}

int GetAngularForce(AngularPosition *out) {
    int code = require_device("GetAngularForce");
    if (code != NO_ERROR_KINOVA) return code;
    memset(out, 0, sizeof *out);
    for (int i = 0; i < 7; i++) {
        float spring = emu.blocked[i] ? emu.stiffness_nm_deg[i] * emu.lag_deg[i] : 0.0f;
        *joint(&out->Actuators, i) = emu.load_nm[i] + spring;
    }
    emu.force_reads++;
    return NO_ERROR_KINOVA;
}

int GetAngularForceGravityFree(AngularPosition *out) {
    int code = require_device("GetAngularForceGravityFree");
    if (code != NO_ERROR_KINOVA) return code;
    memset(out, 0, sizeof *out);
    for (int i = 0; i < 7; i++) {
        float spring = emu.blocked[i] ? emu.stiffness_nm_deg[i] * emu.lag_deg[i] : 0.0f;
        *joint(&out->Actuators, i) = emu.load_nm[i] - emu.gravity_nm[i] + spring;
    }
    emu.gravity_free_reads++;
    return NO_ERROR_KINOVA;
}

int GetAngularCommand(AngularPosition *out) {
    log_call("GetAngularCommand");
    int code = require_device("GetAngularCommand");
    if (code != NO_ERROR_KINOVA) return code;
    memset(out, 0, sizeof *out);
    for (int i = 0; i < 7; i++) *joint(&out->Actuators, i) = emu.q[i];
    for (int i = 0; i < 3; i++) *finger(&out->Fingers, i) = emu.finger_target[i];
    return NO_ERROR_KINOVA;
}

int GetGlobalTrajectoryInfo(TrajectoryFIFO *out) {
    int code = require_device("GetGlobalTrajectoryInfo");
    if (code != NO_ERROR_KINOVA) return code;
    out->TrajectoryCount = (unsigned int)emu.count;
    out->MaxSize = FIFO_SIZE;
    out->UsedPercentage = 100.0f * (float)emu.count / (float)FIFO_SIZE;
    return NO_ERROR_KINOVA;
}

int SetAngularControl(void) {
    log_call("SetAngularControl");
    int code = require_device("SetAngularControl");
    if (code != NO_ERROR_KINOVA) return code;
    emu.angular_control = 1;
    return NO_ERROR_KINOVA;
}

int StartControlAPI(void) {
    log_call("StartControlAPI");
    int code = require_device("StartControlAPI");
    if (code != NO_ERROR_KINOVA) return code;
    emu.control_started = 1;
    return NO_ERROR_KINOVA;
}

int StopControlAPI(void) {
    log_call("StopControlAPI");
    int code = require_device("StopControlAPI");
    if (code != NO_ERROR_KINOVA) return code;
    emu.control_started = 0;
    return NO_ERROR_KINOVA;
}

static int send_point(const char *name, TrajectoryPoint p) {
    log_call(name);
    int code = require_device(name);
    if (code != NO_ERROR_KINOVA) return code;
    if (emu.sends_before_disconnect >= 0 && emu.received >= emu.sends_before_disconnect) {
        emu.disconnected = 1;
        return ERROR_JACO_CONNECTION;
    }
    if (!emu.control_started) return ERROR_FUNCTION_NOT_ACCESSIBLE;
    if (p.Position.Type != ANGULAR_VELOCITY && p.Position.Type != ANGULAR_POSITION)
        return ERROR_INVALID_PARAM;
    if (emu.count >= FIFO_SIZE) return ERROR_OPERATION_INCOMPLETED;
    emu.fifo[(emu.head + emu.count) % FIFO_SIZE] = p;
    emu.count++;
    emu.history[emu.received % HISTORY] = p;
    emu.received++;
    emu.homing = 0;
    return NO_ERROR_KINOVA;
}

int SendAdvanceTrajectory(TrajectoryPoint p) { return send_point("SendAdvanceTrajectory", p); }
int SendBasicTrajectory(TrajectoryPoint p) { return send_point("SendBasicTrajectory", p); }

int EraseAllTrajectories(void) {
    log_call("EraseAllTrajectories");
    int code = require_device("EraseAllTrajectories");
    if (code != NO_ERROR_KINOVA) return code;
    emu.count = 0;
    emu.head = 0;
    emu.erased++;
    memset(emu.qd, 0, sizeof emu.qd);
    return NO_ERROR_KINOVA;
}

int MoveHome(void) {
    log_call("MoveHome");
    int code = require_device("MoveHome");
    if (code != NO_ERROR_KINOVA) return code;
    emu.count = 0;
    emu.hold_active = 0;
    emu.homing = 1;
    return NO_ERROR_KINOVA;
}

int InitFingers(void) {
    log_call("InitFingers");
    int code = require_device("InitFingers");
    if (code != NO_ERROR_KINOVA) return code;
    memset(emu.fingers, 0, sizeof emu.fingers);
    memset(emu.finger_target, 0, sizeof emu.finger_target);
    return NO_ERROR_KINOVA;
}
