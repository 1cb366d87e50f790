/*
 * Checks aacmm_protocol.h and aacmm_decoder.h against the golden vectors. Reads lines on stdin (the test suite
 * turns the JSON vectors into this form, so no JSON parser is needed here):
 *
 *   CRC <hex> <expected crc, decimal>
 *   MSG <name> <type> <seq> <frame hex> <field values in payload order...>
 *       IDENTIFY_REPLY's serial is given as 32 hex digits (the 16 wire bytes).
 *   STREAM <name> <expire 0|1> <stream hex>
 *
 * For CRC and MSG it prints "OK <name>" or "FAIL <name>: <reason>". For STREAM it prints
 * one "FRAME <name> <seq> <type> <payload hex or ->" line per delivered frame, then
 * "STATS <name> <8 counters> <pending bytes>". Exit status 1 if anything failed.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aacmm_decoder.h"

#define MAX_STREAM 4096
#define MAX_LINE (2 * MAX_STREAM + 1024)

static int failures;

static size_t from_hex(const char *hex, uint8_t *out, size_t capacity)
{
    size_t n = strlen(hex) / 2;
    if (n > capacity)
        return (size_t)-1;
    for (size_t i = 0; i < n; i++) {
        unsigned value;
        if (sscanf(hex + 2 * i, "%2x", &value) != 1)
            return (size_t)-1;
        out[i] = (uint8_t)value;
    }
    return n;
}

static void print_hex(const uint8_t *data, size_t n)
{
    if (!n)
        putchar('-');
    for (size_t i = 0; i < n; i++)
        printf("%02x", data[i]);
}

static void fail(const char *name, const char *reason)
{
    failures++;
    printf("FAIL %s: %s\n", name, reason);
}

typedef struct {
    const char *name;
    int count;
    uint8_t seq, type, len;
    uint8_t payload[AACMM_MAX_PAYLOAD];
} capture_t;

static void capture(void *context, uint8_t seq, uint8_t type, const uint8_t *payload,
                    uint8_t len, int known)
{
    capture_t *c = context;
    if (!known)
        return;
    c->count++;
    c->seq = seq;
    c->type = type;
    c->len = len;
    memcpy(c->payload, payload, len);
}

static void print_frame(void *context, uint8_t seq, uint8_t type, const uint8_t *payload,
                        uint8_t len, int known)
{
    if (!known)
        return;
    printf("FRAME %s %u %u ", (const char *)context, seq, type);
    print_hex(payload, len);
    putchar('\n');
}

/* Encodes the message described by values[] with the header's encoder. */
static size_t encode(uint8_t type, uint8_t seq, unsigned long long *v, int n, const char *serial,
                     uint8_t *out)
{
    switch (type) {
    case AACMM_IDENTIFY_REPLY: {
        aacmm_identify_reply_t m = {0};
        if (n != 14 || from_hex(serial, (uint8_t *)m.serial, sizeof m.serial) != sizeof m.serial)
            return 0;
        m.protocol_major = (uint8_t)v[0];
        m.protocol_minor = (uint8_t)v[1];
        m.fw_major = (uint8_t)v[2];
        m.fw_minor = (uint8_t)v[3];
        m.fw_patch = (uint8_t)v[4];
        m.max_rate_hz = (uint16_t)v[5];
        m.clock_hz = (uint32_t)v[6];
        m.boot_id = (uint32_t)v[7];
        for (int j = 0; j < 6; j++)
            m.counts_per_rev[j] = (uint32_t)v[8 + j];
        return aacmm_encode_identify_reply(out, seq, &m);
    }
    case AACMM_ACK: {
        aacmm_ack_t m = {(uint8_t)v[0], (uint8_t)v[1]};
        return n == 2 ? aacmm_encode_ack(out, seq, &m) : 0;
    }
    case AACMM_NAK: {
        aacmm_nak_t m = {(uint8_t)v[0], (uint8_t)v[1], (uint8_t)v[2]};
        return n == 3 ? aacmm_encode_nak(out, seq, &m) : 0;
    }
    case AACMM_CLOCK: {
        aacmm_clock_t m = {(uint8_t)v[0], (uint64_t)v[1]};
        return n == 2 ? aacmm_encode_clock(out, seq, &m) : 0;
    }
    case AACMM_SAMPLE: {
        aacmm_sample_t m = {0};
        if (n != 8)
            return 0;
        m.time = (uint32_t)v[0];
        for (int j = 0; j < 6; j++)
            m.counts[j] = (uint32_t)v[1 + j];
        m.flags = (uint16_t)v[7];
        return aacmm_encode_sample(out, seq, &m);
    }
    case AACMM_PROBE_EVENT: {
        aacmm_probe_event_t m = {0};
        if (n != 9)
            return 0;
        m.event_id = (uint32_t)v[0];
        m.time = (uint32_t)v[1];
        for (int j = 0; j < 6; j++)
            m.counts[j] = (uint32_t)v[2 + j];
        m.flags = (uint16_t)v[8];
        return aacmm_encode_probe_event(out, seq, &m);
    }
    case AACMM_BUTTON_EVENT: {
        aacmm_button_event_t m = {(uint32_t)v[0], (uint8_t)v[1], (uint8_t)v[2]};
        return n == 3 ? aacmm_encode_button_event(out, seq, &m) : 0;
    }
    case AACMM_STATUS: {
        aacmm_status_t m = {(uint8_t)v[0], (uint8_t)v[1], (uint16_t)v[2], (uint32_t)v[3]};
        return n == 4 ? aacmm_encode_status(out, seq, &m) : 0;
    }
    case AACMM_IDENTIFY:
    case AACMM_STOP_STREAM:
    case AACMM_GET_CLOCK:
    case AACMM_PING:
        return n == 0 ? aacmm_encode_empty(out, seq, type) : 0;
    case AACMM_START_STREAM: {
        aacmm_start_stream_t m = {(uint16_t)v[0]};
        return n == 1 ? aacmm_encode_start_stream(out, seq, &m) : 0;
    }
    case AACMM_RESEND_EVENTS: {
        aacmm_resend_events_t m = {(uint32_t)v[0], (uint16_t)v[1]};
        return n == 2 ? aacmm_encode_resend_events(out, seq, &m) : 0;
    }
    case AACMM_TEMPERATURE: {
        aacmm_temperature_t m = {0};
        if (n != 3 + (int)AACMM_TEMPERATURE_SENSORS)
            return 0;
        m.time = (uint32_t)v[0];
        m.count = (uint8_t)v[1];
        m.valid_mask = (uint16_t)v[2];
        for (unsigned i = 0; i < AACMM_TEMPERATURE_SENSORS; i++)
            m.centi_celsius[i] = (int16_t)(uint16_t)v[3 + i]; /* strtoull wraps negatives */
        return aacmm_encode_temperature(out, seq, &m);
    }
    case AACMM_SET_TEMPERATURE_REPORTS: {
        aacmm_set_temperature_reports_t m = {(uint16_t)v[0]};
        return n == 1 ? aacmm_encode_set_temperature_reports(out, seq, &m) : 0;
    }
    default:
        return 0;
    }
}

/* Re-parses command payloads with the device-side parsers and re-encodes them. */
static int parsers_agree(const capture_t *c, const uint8_t *frame, size_t size)
{
    uint8_t again[AACMM_MAX_FRAME];
    size_t n;
    if (c->type == AACMM_START_STREAM) {
        aacmm_start_stream_t m = aacmm_parse_start_stream(c->payload);
        n = aacmm_encode_start_stream(again, c->seq, &m);
    } else if (c->type == AACMM_RESEND_EVENTS) {
        aacmm_resend_events_t m = aacmm_parse_resend_events(c->payload);
        n = aacmm_encode_resend_events(again, c->seq, &m);
    } else if (c->type == AACMM_SET_TEMPERATURE_REPORTS) {
        aacmm_set_temperature_reports_t m = aacmm_parse_set_temperature_reports(c->payload);
        n = aacmm_encode_set_temperature_reports(again, c->seq, &m);
    } else {
        return 1;
    }
    return n == size && memcmp(again, frame, size) == 0;
}

static void check_message(char *name, char *rest)
{
    unsigned type, seq;
    char hex[2 * AACMM_MAX_FRAME + 2], serial[64] = "";
    int used = 0;
    if (sscanf(rest, "%u %u %141s%n", &type, &seq, hex, &used) != 3) {
        fail(name, "malformed MSG line");
        return;
    }
    unsigned long long values[24];
    int n = 0;
    char *cursor = rest + used, *token;
    while ((token = strtok(cursor, " \n")) != NULL && n < 24) {
        cursor = NULL;
        if (type == AACMM_IDENTIFY_REPLY && n == 8 && serial[0] == '\0') {
            snprintf(serial, sizeof serial, "%s", token);
            continue;
        }
        values[n++] = strtoull(token, NULL, 10);
    }
    uint8_t expected[AACMM_MAX_FRAME], encoded[AACMM_MAX_FRAME];
    size_t size = from_hex(hex, expected, sizeof expected);
    size_t got = encode((uint8_t)type, (uint8_t)seq, values, n, serial, encoded);
    if (got == 0 || got != size || memcmp(encoded, expected, size) != 0) {
        fail(name, "encoder output differs from the vector");
        return;
    }
    if (aacmm_payload_length((uint8_t)type) + AACMM_FRAME_OVERHEAD != size) {
        fail(name, "payload length table disagrees");
        return;
    }
    aacmm_decoder_t decoder;
    capture_t c = {name, 0, 0, 0, 0, {0}};
    aacmm_decoder_init(&decoder, capture, &c);
    aacmm_decoder_feed(&decoder, expected, size);
    if (c.count != 1 || c.seq != seq || c.type != type || c.len + AACMM_FRAME_OVERHEAD != size ||
        memcmp(c.payload, expected + 4, c.len) != 0 || decoder.used != 0 ||
        decoder.stats.bytes_discarded != 0) {
        fail(name, "decoder did not deliver exactly this frame");
        return;
    }
    if (!parsers_agree(&c, expected, size)) {
        fail(name, "command parser disagrees");
        return;
    }
    printf("OK %s\n", name);
}

static void check_crc(char *rest)
{
    char hex[MAX_LINE];
    unsigned long expected;
    static uint8_t data[MAX_STREAM];
    if (sscanf(rest, "%s %lu", hex, &expected) != 2) {
        fail("crc", "malformed CRC line");
        return;
    }
    size_t n = from_hex(hex, data, sizeof data);
    if (n == (size_t)-1 || aacmm_crc16(data, n) != expected)
        fail("crc", "CRC differs");
    else
        printf("OK crc\n");
}

static void run_stream(char *name, char *rest)
{
    int expire;
    static char hex[MAX_LINE];
    static uint8_t data[MAX_STREAM];
    if (sscanf(rest, "%d %s", &expire, hex) != 2) {
        fail(name, "malformed STREAM line");
        return;
    }
    size_t n = from_hex(hex, data, sizeof data);
    if (n == (size_t)-1) {
        fail(name, "stream too long");
        return;
    }
    aacmm_decoder_t d;
    aacmm_decoder_init(&d, print_frame, name);
    aacmm_decoder_feed(&d, data, n);
    if (expire)
        aacmm_decoder_expire(&d);
    const aacmm_decoder_stats_t *s = &d.stats;
    printf("STATS %s %u %u %u %u %u %u %u %u %u\n", name, s->bytes_received, s->bytes_discarded,
           s->frames, s->crc_errors, s->length_errors, s->unknown_types, s->sequence_gaps,
           s->expired, d.used);
}

int main(void)
{
    static char line[MAX_LINE];
    while (fgets(line, sizeof line, stdin)) {
        char kind[16], name[128];
        int used = 0;
        if (sscanf(line, "%15s%n", kind, &used) != 1)
            continue;
        if (strcmp(kind, "CRC") == 0) {
            check_crc(line + used);
            continue;
        }
        int more = 0;
        if (sscanf(line + used, "%127s%n", name, &more) != 1) {
            fail("?", "line without a name");
            continue;
        }
        char *rest = line + used + more;
        if (strcmp(kind, "MSG") == 0)
            check_message(name, rest);
        else if (strcmp(kind, "STREAM") == 0)
            run_stream(name, rest);
        else
            fail(name, "unknown line kind");
    }
    return failures ? 1 : 0;
}
