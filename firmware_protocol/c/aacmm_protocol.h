/*
 * AACMM arm wire protocol 1.0: constants, payload layouts, CRC and encoders (the stream
 * decoder is in aacmm_decoder.h). Header-only C99 (plus C11 _Static_assert), no dynamic memory,
 * independent of the host's byte order. SPEC.md is normative; this file must agree with it
 * and with the golden vectors (checked by vector_check.c in the test suite).
 */
#ifndef AACMM_PROTOCOL_H
#define AACMM_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define AACMM_PROTOCOL_MAJOR 1u
#define AACMM_PROTOCOL_MINOR 1u

#define AACMM_SYNC 0xA5u
#define AACMM_MAX_PAYLOAD 64u
#define AACMM_FRAME_OVERHEAD 6u /* SYNC, LEN, SEQ, TYPE, CRC low, CRC high */
#define AACMM_MAX_FRAME (AACMM_MAX_PAYLOAD + AACMM_FRAME_OVERHEAD)
#define AACMM_JOINTS 6u
#define AACMM_SERIAL_LENGTH 16u

#define AACMM_CRC_INIT 0xFFFFu
#define AACMM_CRC_POLY 0x1021u
#define AACMM_CRC_CHECK 0x29B1u /* CRC of the ASCII bytes "123456789" */

/* TYPE byte: device -> host 0x01..0x7F, host -> device 0x80..0xFF. */
enum aacmm_type {
    AACMM_IDENTIFY_REPLY = 0x01,
    AACMM_ACK = 0x02,
    AACMM_NAK = 0x03,
    AACMM_CLOCK = 0x04,
    AACMM_SAMPLE = 0x10,
    AACMM_PROBE_EVENT = 0x11,
    AACMM_BUTTON_EVENT = 0x12,
    AACMM_STATUS = 0x13,
    AACMM_TEMPERATURE = 0x14, /* since 1.1 */
    AACMM_IDENTIFY = 0x81,
    AACMM_START_STREAM = 0x82,
    AACMM_STOP_STREAM = 0x83,
    AACMM_GET_CLOCK = 0x84,
    AACMM_PING = 0x85,
    AACMM_RESEND_EVENTS = 0x86,
    AACMM_SET_TEMPERATURE_REPORTS = 0x87 /* since 1.1 */
};

/* Fixed payload lengths (LEN). */
#define AACMM_LEN_IDENTIFY_REPLY 56u
#define AACMM_LEN_ACK 2u
#define AACMM_LEN_NAK 3u
#define AACMM_LEN_CLOCK 9u
#define AACMM_LEN_SAMPLE 30u
#define AACMM_LEN_PROBE_EVENT 34u
#define AACMM_LEN_BUTTON_EVENT 6u
#define AACMM_LEN_STATUS 8u
#define AACMM_LEN_IDENTIFY 0u
#define AACMM_LEN_START_STREAM 2u
#define AACMM_LEN_STOP_STREAM 0u
#define AACMM_LEN_GET_CLOCK 0u
#define AACMM_LEN_PING 0u
#define AACMM_LEN_RESEND_EVENTS 6u
#define AACMM_LEN_TEMPERATURE 40u
#define AACMM_LEN_SET_TEMPERATURE_REPORTS 2u
#define AACMM_TEMPERATURE_SENSORS 16u
#define AACMM_TEMPERATURE_SINCE_MINOR 1u

/* flags of SAMPLE and PROBE_EVENT */
#define AACMM_FLAG_PROBE_CONTACT 0x0001u
#define AACMM_FLAG_BUTTON_1 0x0002u
#define AACMM_FLAG_BUTTON_2 0x0004u
#define AACMM_FLAG_ENCODER_ERROR(joint) ((uint16_t)(0x0080u << (joint))) /* joint 1..6 */
#define AACMM_FLAG_ENCODER_ERRORS 0x3F00u
#define AACMM_FLAG_SAMPLE_OVERRUN 0x4000u
#define AACMM_FLAG_REPLAY 0x8000u

/* NAK error codes */
#define AACMM_NAK_UNKNOWN_COMMAND 1u
#define AACMM_NAK_BAD_ARGUMENT 2u
#define AACMM_NAK_NOT_ALLOWED 3u
#define AACMM_NAK_EVENT_GONE 4u

/* STATUS state */
#define AACMM_STATE_IDLE 0u
#define AACMM_STATE_STREAMING 1u

/*
 * Wire layouts. Packed, fields in wire order. On a little-endian MCU they may be memcpy'd
 * to/from the payload; the encoders below serialise field by field and work on any CPU.
 */
#pragma pack(push, 1)
typedef struct {
    uint8_t sync;
    uint8_t len;
    uint8_t seq;
    uint8_t type;
} aacmm_header_t;

typedef struct {
    uint8_t protocol_major;
    uint8_t protocol_minor;
    uint8_t fw_major;
    uint8_t fw_minor;
    uint8_t fw_patch;
    uint8_t reserved; /* 0 */
    uint16_t max_rate_hz;
    uint32_t clock_hz;
    uint32_t boot_id;
    char serial[AACMM_SERIAL_LENGTH]; /* printable ASCII, NUL padded */
    uint32_t counts_per_rev[AACMM_JOINTS];
} aacmm_identify_reply_t;

typedef struct {
    uint8_t acked_seq;
    uint8_t acked_type;
} aacmm_ack_t;

typedef struct {
    uint8_t acked_seq;
    uint8_t acked_type;
    uint8_t error;
} aacmm_nak_t;

typedef struct {
    uint8_t acked_seq;
    uint64_t clock;
} aacmm_clock_t;

typedef struct {
    uint32_t time;
    uint32_t counts[AACMM_JOINTS];
    uint16_t flags;
} aacmm_sample_t;

typedef struct {
    uint32_t event_id;
    uint32_t time;
    uint32_t counts[AACMM_JOINTS];
    uint16_t flags;
} aacmm_probe_event_t;

typedef struct {
    uint32_t time;
    uint8_t buttons;
    uint8_t changed;
} aacmm_button_event_t;

typedef struct {
    uint8_t state;
    uint8_t joint_error_mask;
    uint16_t error_code;
    uint32_t overruns;
} aacmm_status_t;

typedef struct {
    uint16_t rate_hz;
} aacmm_start_stream_t;

typedef struct {
    uint32_t first_event_id;
    uint16_t count;
} aacmm_resend_events_t;

typedef struct {
    uint32_t time;
    uint8_t count;      /* sensors the arm has, 1..16 */
    uint8_t reserved;   /* 0 */
    uint16_t valid_mask; /* bit i: sensor i's reading is valid */
    int16_t centi_celsius[AACMM_TEMPERATURE_SENSORS]; /* 0.01 degC; 0 beyond count */
} aacmm_temperature_t;

typedef struct {
    uint16_t interval_ms; /* 0: stop; otherwise 100..60000 */
} aacmm_set_temperature_reports_t;
#pragma pack(pop)

_Static_assert(sizeof(aacmm_header_t) == 4, "frame header is 4 bytes");
_Static_assert(sizeof(aacmm_identify_reply_t) == AACMM_LEN_IDENTIFY_REPLY, "IDENTIFY_REPLY");
_Static_assert(sizeof(aacmm_ack_t) == AACMM_LEN_ACK, "ACK");
_Static_assert(sizeof(aacmm_nak_t) == AACMM_LEN_NAK, "NAK");
_Static_assert(sizeof(aacmm_clock_t) == AACMM_LEN_CLOCK, "CLOCK");
_Static_assert(sizeof(aacmm_sample_t) == AACMM_LEN_SAMPLE, "SAMPLE");
_Static_assert(sizeof(aacmm_probe_event_t) == AACMM_LEN_PROBE_EVENT, "PROBE_EVENT");
_Static_assert(sizeof(aacmm_button_event_t) == AACMM_LEN_BUTTON_EVENT, "BUTTON_EVENT");
_Static_assert(sizeof(aacmm_status_t) == AACMM_LEN_STATUS, "STATUS");
_Static_assert(sizeof(aacmm_start_stream_t) == AACMM_LEN_START_STREAM, "START_STREAM");
_Static_assert(sizeof(aacmm_resend_events_t) == AACMM_LEN_RESEND_EVENTS, "RESEND_EVENTS");
_Static_assert(sizeof(aacmm_temperature_t) == AACMM_LEN_TEMPERATURE, "TEMPERATURE");
_Static_assert(sizeof(aacmm_set_temperature_reports_t) == AACMM_LEN_SET_TEMPERATURE_REPORTS,
               "SET_TEMPERATURE_REPORTS");
_Static_assert(AACMM_LEN_SAMPLE + AACMM_FRAME_OVERHEAD == 36, "a SAMPLE frame is 36 bytes");

/* Payload length of a known TYPE, or -1 for a TYPE this version does not define. */
static inline int aacmm_payload_length(uint8_t type)
{
    switch (type) {
    case AACMM_IDENTIFY_REPLY: return AACMM_LEN_IDENTIFY_REPLY;
    case AACMM_ACK: return AACMM_LEN_ACK;
    case AACMM_NAK: return AACMM_LEN_NAK;
    case AACMM_CLOCK: return AACMM_LEN_CLOCK;
    case AACMM_SAMPLE: return AACMM_LEN_SAMPLE;
    case AACMM_PROBE_EVENT: return AACMM_LEN_PROBE_EVENT;
    case AACMM_BUTTON_EVENT: return AACMM_LEN_BUTTON_EVENT;
    case AACMM_STATUS: return AACMM_LEN_STATUS;
    case AACMM_IDENTIFY: return AACMM_LEN_IDENTIFY;
    case AACMM_START_STREAM: return AACMM_LEN_START_STREAM;
    case AACMM_STOP_STREAM: return AACMM_LEN_STOP_STREAM;
    case AACMM_GET_CLOCK: return AACMM_LEN_GET_CLOCK;
    case AACMM_PING: return AACMM_LEN_PING;
    case AACMM_RESEND_EVENTS: return AACMM_LEN_RESEND_EVENTS;
    case AACMM_TEMPERATURE: return AACMM_LEN_TEMPERATURE;
    case AACMM_SET_TEMPERATURE_REPORTS: return AACMM_LEN_SET_TEMPERATURE_REPORTS;
    default: return -1;
    }
}

/* ---- CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0) ---- */

static inline uint16_t aacmm_crc16_update(uint16_t crc, const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (int bit = 0; bit < 8; bit++)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ AACMM_CRC_POLY) : (uint16_t)(crc << 1);
    }
    return crc;
}

static inline uint16_t aacmm_crc16(const uint8_t *data, size_t n)
{
    return aacmm_crc16_update(AACMM_CRC_INIT, data, n);
}

/* ---- little-endian field access ---- */

static inline void aacmm_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static inline void aacmm_put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static inline void aacmm_put_u64(uint8_t *p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static inline uint16_t aacmm_get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static inline uint32_t aacmm_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* ---- encoders: each writes one whole frame to out and returns its length ---- */

/* Wraps payload[0..len) (len <= 64) into a frame; out needs len + 6 bytes (payload may be
 * out + 4, i.e. already in place). */
static inline size_t aacmm_frame(uint8_t *out, uint8_t type, uint8_t seq, const uint8_t *payload,
                                 uint8_t len)
{
    if (payload != out + 4 && len)
        memmove(out + 4, payload, len);
    out[0] = AACMM_SYNC;
    out[1] = len;
    out[2] = seq;
    out[3] = type;
    aacmm_put_u16(out + 4 + len, aacmm_crc16(out + 1, (size_t)len + 3));
    return (size_t)len + AACMM_FRAME_OVERHEAD;
}

static inline size_t aacmm_encode_identify_reply(uint8_t *out, uint8_t seq,
                                                 const aacmm_identify_reply_t *m)
{
    uint8_t *p = out + 4;
    p[0] = m->protocol_major;
    p[1] = m->protocol_minor;
    p[2] = m->fw_major;
    p[3] = m->fw_minor;
    p[4] = m->fw_patch;
    p[5] = 0;
    aacmm_put_u16(p + 6, m->max_rate_hz);
    aacmm_put_u32(p + 8, m->clock_hz);
    aacmm_put_u32(p + 12, m->boot_id);
    memcpy(p + 16, m->serial, AACMM_SERIAL_LENGTH);
    for (unsigned j = 0; j < AACMM_JOINTS; j++)
        aacmm_put_u32(p + 32 + 4 * j, m->counts_per_rev[j]);
    return aacmm_frame(out, AACMM_IDENTIFY_REPLY, seq, p, AACMM_LEN_IDENTIFY_REPLY);
}

static inline size_t aacmm_encode_ack(uint8_t *out, uint8_t seq, const aacmm_ack_t *m)
{
    out[4] = m->acked_seq;
    out[5] = m->acked_type;
    return aacmm_frame(out, AACMM_ACK, seq, out + 4, AACMM_LEN_ACK);
}

static inline size_t aacmm_encode_nak(uint8_t *out, uint8_t seq, const aacmm_nak_t *m)
{
    out[4] = m->acked_seq;
    out[5] = m->acked_type;
    out[6] = m->error;
    return aacmm_frame(out, AACMM_NAK, seq, out + 4, AACMM_LEN_NAK);
}

static inline size_t aacmm_encode_clock(uint8_t *out, uint8_t seq, const aacmm_clock_t *m)
{
    out[4] = m->acked_seq;
    aacmm_put_u64(out + 5, m->clock);
    return aacmm_frame(out, AACMM_CLOCK, seq, out + 4, AACMM_LEN_CLOCK);
}

static inline void aacmm_put_counts(uint8_t *p, const uint32_t counts[AACMM_JOINTS])
{
    for (unsigned j = 0; j < AACMM_JOINTS; j++)
        aacmm_put_u32(p + 4 * j, counts[j]);
}

static inline size_t aacmm_encode_sample(uint8_t *out, uint8_t seq, const aacmm_sample_t *m)
{
    uint32_t counts[AACMM_JOINTS];
    memcpy(counts, m->counts, sizeof counts); /* the packed member may be unaligned */
    aacmm_put_u32(out + 4, m->time);
    aacmm_put_counts(out + 8, counts);
    aacmm_put_u16(out + 32, m->flags);
    return aacmm_frame(out, AACMM_SAMPLE, seq, out + 4, AACMM_LEN_SAMPLE);
}

static inline size_t aacmm_encode_probe_event(uint8_t *out, uint8_t seq,
                                              const aacmm_probe_event_t *m)
{
    uint32_t counts[AACMM_JOINTS];
    memcpy(counts, m->counts, sizeof counts);
    aacmm_put_u32(out + 4, m->event_id);
    aacmm_put_u32(out + 8, m->time);
    aacmm_put_counts(out + 12, counts);
    aacmm_put_u16(out + 36, m->flags);
    return aacmm_frame(out, AACMM_PROBE_EVENT, seq, out + 4, AACMM_LEN_PROBE_EVENT);
}

static inline size_t aacmm_encode_button_event(uint8_t *out, uint8_t seq,
                                               const aacmm_button_event_t *m)
{
    aacmm_put_u32(out + 4, m->time);
    out[8] = m->buttons;
    out[9] = m->changed;
    return aacmm_frame(out, AACMM_BUTTON_EVENT, seq, out + 4, AACMM_LEN_BUTTON_EVENT);
}

static inline size_t aacmm_encode_status(uint8_t *out, uint8_t seq, const aacmm_status_t *m)
{
    out[4] = m->state;
    out[5] = m->joint_error_mask;
    aacmm_put_u16(out + 6, m->error_code);
    aacmm_put_u32(out + 8, m->overruns);
    return aacmm_frame(out, AACMM_STATUS, seq, out + 4, AACMM_LEN_STATUS);
}

/* IDENTIFY, STOP_STREAM, GET_CLOCK, PING: no payload. */
static inline size_t aacmm_encode_empty(uint8_t *out, uint8_t seq, uint8_t type)
{
    return aacmm_frame(out, type, seq, out + 4, 0);
}

static inline size_t aacmm_encode_start_stream(uint8_t *out, uint8_t seq,
                                               const aacmm_start_stream_t *m)
{
    aacmm_put_u16(out + 4, m->rate_hz);
    return aacmm_frame(out, AACMM_START_STREAM, seq, out + 4, AACMM_LEN_START_STREAM);
}

static inline size_t aacmm_encode_resend_events(uint8_t *out, uint8_t seq,
                                                const aacmm_resend_events_t *m)
{
    aacmm_put_u32(out + 4, m->first_event_id);
    aacmm_put_u16(out + 8, m->count);
    return aacmm_frame(out, AACMM_RESEND_EVENTS, seq, out + 4, AACMM_LEN_RESEND_EVENTS);
}

static inline size_t aacmm_encode_temperature(uint8_t *out, uint8_t seq,
                                              const aacmm_temperature_t *m)
{
    int16_t values[AACMM_TEMPERATURE_SENSORS];
    memcpy(values, m->centi_celsius, sizeof values);
    aacmm_put_u32(out + 4, m->time);
    out[8] = m->count;
    out[9] = 0;
    aacmm_put_u16(out + 10, m->valid_mask);
    for (unsigned i = 0; i < AACMM_TEMPERATURE_SENSORS; i++)
        aacmm_put_u16(out + 12 + 2 * i, (uint16_t)values[i]);
    return aacmm_frame(out, AACMM_TEMPERATURE, seq, out + 4, AACMM_LEN_TEMPERATURE);
}

static inline size_t aacmm_encode_set_temperature_reports(
    uint8_t *out, uint8_t seq, const aacmm_set_temperature_reports_t *m)
{
    aacmm_put_u16(out + 4, m->interval_ms);
    return aacmm_frame(out, AACMM_SET_TEMPERATURE_REPORTS, seq, out + 4,
                       AACMM_LEN_SET_TEMPERATURE_REPORTS);
}

/* ---- command payload parsers (the device side) ---- */

static inline aacmm_start_stream_t aacmm_parse_start_stream(const uint8_t *payload)
{
    aacmm_start_stream_t m;
    m.rate_hz = aacmm_get_u16(payload);
    return m;
}

static inline aacmm_resend_events_t aacmm_parse_resend_events(const uint8_t *payload)
{
    aacmm_resend_events_t m;
    m.first_event_id = aacmm_get_u32(payload);
    m.count = aacmm_get_u16(payload + 4);
    return m;
}

static inline aacmm_set_temperature_reports_t aacmm_parse_set_temperature_reports(
    const uint8_t *payload)
{
    aacmm_set_temperature_reports_t m;
    m.interval_ms = aacmm_get_u16(payload);
    return m;
}

#endif /* AACMM_PROTOCOL_H */
