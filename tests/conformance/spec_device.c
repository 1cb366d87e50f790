/*
 * spec_device.c: the device side of an AACMM arm, written from firmware_protocol/SPEC.md
 * (protocol 1.0) alone, without looking at the reference implementations. It exists to prove
 * that the specification is complete: if the daemon's host side talks to this device, a
 * third-party firmware written from the text will work too.
 *
 * It opens a new pseudo-terminal, prints "PTY <path>" on stdout and then behaves as an arm
 * holding a fixed pose. On SIGTERM/SIGINT (or after --lifetime-s) it prints one "STATS ..."
 * line with its own receive counters, so a test can check the host's encoder as well. Two
 * moments a test may wait for are announced as they happen, "NOTE overrun" (the first SAMPLE
 * dropped), "NOTE probes-done" (the last trigger of --probe-count fired) and "NOTE expired"
 * (the idle rule freed a partial frame), so no test has to guess how long they take.
 *
 * Build: gcc -std=c99 -O2 -Wall -Wextra -o spec_device spec_device.c
 */
#define _XOPEN_SOURCE 600

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

/* Section 3: frame layout. */
#define SYNC 0xA5u
#define MAX_LEN 64u
#define MAX_FRAME 70u

/* Section 7: message types. */
enum {
    T_IDENTIFY_REPLY = 0x01,
    T_ACK = 0x02,
    T_NAK = 0x03,
    T_CLOCK = 0x04,
    T_SAMPLE = 0x10,
    T_PROBE_EVENT = 0x11,
    T_BUTTON_EVENT = 0x12,
    T_STATUS = 0x13,
    T_IDENTIFY = 0x81,
    T_START_STREAM = 0x82,
    T_STOP_STREAM = 0x83,
    T_GET_CLOCK = 0x84,
    T_PING = 0x85,
    T_RESEND_EVENTS = 0x86
};

/* Section 7: NAK error codes. */
enum { E_UNKNOWN_COMMAND = 1, E_BAD_ARGUMENT = 2, E_NOT_ALLOWED = 3, E_EVENT_GONE = 4 };

/* Section 8: flags. */
#define F_PROBE_CONTACT 0x0001u
#define F_SAMPLE_OVERRUN 0x4000u
#define F_REPLAY 0x8000u

#define T_IDLE_MS 50u         /* section 6 idle rule: device may use 10..100 ms */
#define PRIO_CAPACITY 1024u   /* non-SAMPLE frames waiting for the link (section 10: >= 16) */
#define SAMPLE_CAPACITY 32u   /* SAMPLEs waiting; beyond this the oldest is dropped */
#define PROBE_LEN 34u
#define SAMPLE_LEN 30u

static const struct {
    uint8_t type;
    uint8_t len;
} CATALOGUE[] = {
    {T_IDENTIFY_REPLY, 56}, {T_ACK, 2},          {T_NAK, 3},        {T_CLOCK, 9},
    {T_SAMPLE, 30},         {T_PROBE_EVENT, 34}, {T_BUTTON_EVENT, 6}, {T_STATUS, 8},
    {T_IDENTIFY, 0},        {T_START_STREAM, 2}, {T_STOP_STREAM, 0}, {T_GET_CLOCK, 0},
    {T_PING, 0},            {T_RESEND_EVENTS, 6},
};

/* Fixed payload length of a catalogued TYPE, or -1 for a TYPE unknown in 1.0. */
static int catalogue_len(uint8_t type)
{
    for (size_t i = 0; i < sizeof CATALOGUE / sizeof CATALOGUE[0]; i++)
        if (CATALOGUE[i].type == type)
            return CATALOGUE[i].len;
    return -1;
}

/* Section 4: CRC-16/CCITT-FALSE, bitwise. */
static uint16_t crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0xFFFF;
    for (size_t i = 0; i < n; i++) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (int b = 0; b < 8; b++)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

/* Section 1: little-endian, byte by byte, so the host CPU's byte order never matters. */
static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static void put_u64(uint8_t *p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

/* Section 3: one frame; returns its length (len + 6). */
static size_t encode_frame(uint8_t *out, uint8_t seq, uint8_t type, const uint8_t *payload,
                           uint8_t len)
{
    out[0] = SYNC;
    out[1] = len;
    out[2] = seq;
    out[3] = type;
    if (len)
        memcpy(out + 4, payload, len);
    put_u16(out + 4 + len, crc16(out + 1, (size_t)len + 3));
    return (size_t)len + 6;
}

struct config {
    uint32_t counts[6];
    uint32_t cpr[6];
    double deg[6];
    int pose_in_deg;
    uint32_t clock_hz;
    uint16_t max_rate_hz;
    uint32_t boot_id;
    char serial[16];
    uint8_t fw[3];
    uint32_t probe_ms;
    uint32_t probe_count;
    uint32_t ring_size;
    double uptime_s;
    uint16_t fault;
    double lifetime_s;
    uint32_t lose_every; /* link fault: every Nth live PROBE_EVENT never reaches the wire */
    uint32_t prio_room;  /* non-SAMPLE frames the device holds for a link that does not drain */
    uint32_t events_issued; /* ids issued before the process started: a long-running boot */
};

struct msg {
    uint8_t type;
    uint8_t len;
    uint8_t latch_clock; /* CLOCK: fill in the clock when the frame goes on the wire */
    uint32_t skipped;    /* frames discarded for lack of room just before this one */
    uint8_t payload[MAX_LEN];
};

struct queue {
    struct msg *items;
    size_t cap, head, count;
};

struct rx_counters {
    unsigned long frames, bytes_received, bytes_discarded, crc_errors, length_errors,
        unknown_types, sequence_gaps, expired, ignored;
};

struct device {
    struct config cfg;
    int fd;
    int connected;
    struct timespec t0;
    uint64_t uptime_ticks;
    /* receive side: the section 6 decoder */
    uint8_t rx[MAX_FRAME];
    size_t rx_n;
    int rx_expect_valid;
    uint8_t rx_expect;
    uint64_t rx_last_tick;
    struct rx_counters rxc;
    /* transmit side */
    uint8_t tx_seq;
    uint8_t wire[MAX_FRAME];
    size_t wire_len, wire_off;
    struct queue prio, samples;
    uint32_t skips; /* discarded non-SAMPLE frames whose SEQ values are not yet consumed */
    int overrun_pending;
    uint32_t overruns;
    int overrun_noted;
    unsigned long tx_frames, tx_lost;
    /* streaming */
    int streaming;
    uint16_t rate_hz;
    uint64_t period, next_sample, next_status;
    /* probe events */
    int probe_armed;
    uint64_t probe_period, next_probe;
    uint32_t last_event_id;
    uint8_t (*ring)[PROBE_LEN];
};

static volatile sig_atomic_t g_stop;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

/* A moment a test waits for, on stdout at once. */
static void note(const char *what)
{
    printf("NOTE %s\n", what);
    fflush(stdout);
}

static void die(const char *what)
{
    fprintf(stderr, "spec_device: %s\n", what);
    exit(2);
}

/* Section 13: ticks since "power-up" (the process start minus --uptime-s). */
static uint64_t now_ticks(const struct device *d)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    uint64_t sec = (uint64_t)(ts.tv_sec - d->t0.tv_sec);
    long nsec = ts.tv_nsec - d->t0.tv_nsec;
    if (nsec < 0) {
        sec--;
        nsec += 1000000000L;
    }
    return d->uptime_ticks + sec * d->cfg.clock_hz +
           (uint64_t)nsec * d->cfg.clock_hz / 1000000000ULL;
}

static uint64_t ms_to_ticks(const struct device *d, uint64_t ms)
{
    return ms * d->cfg.clock_hz / 1000u;
}

static int push(struct queue *q, const struct msg *m)
{
    if (q->count == q->cap)
        return 0;
    q->items[(q->head + q->count) % q->cap] = *m;
    q->count++;
    return 1;
}

static int pop(struct queue *q, struct msg *m)
{
    if (q->count == 0)
        return 0;
    *m = q->items[q->head];
    q->head = (q->head + 1) % q->cap;
    q->count--;
    return 1;
}

/*
 * Everything but SAMPLE: never dropped in favour of a SAMPLE (section 10, transmit priority).
 * When the link does not drain and the room is full, the frame is discarded but its SEQ value
 * is still consumed, where the frame would have gone on the wire ("Blocked link", section 5),
 * so that the host counts it lost and re-requests events.
 */
static void send_prio(struct device *d, uint8_t type, const uint8_t *payload, uint8_t len,
                      int latch_clock)
{
    if (!d->connected)
        return;
    struct msg m = {type, len, (uint8_t)latch_clock, d->skips, {0}};
    if (len)
        memcpy(m.payload, payload, len);
    if (d->prio.count < d->cfg.prio_room && push(&d->prio, &m)) {
        d->skips = 0;
        return;
    }
    d->tx_lost++;
    d->skips++;
}

static void send_ack(struct device *d, uint8_t seq, uint8_t type)
{
    uint8_t p[2] = {seq, type};
    send_prio(d, T_ACK, p, 2, 0);
}

static void send_nak(struct device *d, uint8_t seq, uint8_t type, uint8_t error)
{
    uint8_t p[3] = {seq, type, error};
    send_prio(d, T_NAK, p, 3, 0);
}

static void send_status(struct device *d)
{
    uint8_t p[8] = {0};
    p[0] = (uint8_t)(d->streaming ? 1 : 0);
    p[1] = 0; /* joint_error_mask: the simulated encoders never fail */
    put_u16(p + 2, d->cfg.fault);
    put_u32(p + 4, d->overruns);
    send_prio(d, T_STATUS, p, 8, 0);
}

static void send_identify_reply(struct device *d)
{
    uint8_t p[56] = {0};
    p[0] = 1; /* protocol 1.0 */
    p[1] = 0;
    p[2] = d->cfg.fw[0];
    p[3] = d->cfg.fw[1];
    p[4] = d->cfg.fw[2];
    put_u16(p + 6, d->cfg.max_rate_hz);
    put_u32(p + 8, d->cfg.clock_hz);
    put_u32(p + 12, d->cfg.boot_id);
    memcpy(p + 16, d->cfg.serial, 16);
    for (int j = 0; j < 6; j++)
        put_u32(p + 32 + 4 * j, d->cfg.cpr[j]);
    send_prio(d, T_IDENTIFY_REPLY, p, 56, 0);
}

/* A SAMPLE latched at `tick`; when the queue is full the oldest waiting one is dropped. */
static void emit_sample(struct device *d, uint64_t tick)
{
    struct msg m = {T_SAMPLE, SAMPLE_LEN, 0, 0, {0}};
    put_u32(m.payload, (uint32_t)tick);
    for (int j = 0; j < 6; j++)
        put_u32(m.payload + 4 + 4 * j, d->cfg.counts[j]);
    put_u16(m.payload + 28, 0);
    if (d->samples.count == d->samples.cap) {
        struct msg dropped;
        pop(&d->samples, &dropped);
        d->overruns++;
        d->overrun_pending = 1;
        if (!d->overrun_noted) {
            d->overrun_noted = 1;
            note("overrun");
        }
    }
    push(&d->samples, &m);
}

/* Section 11.1: latch clock and counts at the trigger instant, keep in the ring, send. */
static void fire_probe(struct device *d, uint64_t tick)
{
    if (d->last_event_id == UINT32_MAX) {
        /* Section 11.2: ids never wrap. Without a reset there is no id for this trigger. */
        fprintf(stderr, "spec_device: event id %lu was the last of this boot; trigger lost\n",
                (unsigned long)UINT32_MAX);
        d->probe_armed = 0;
        return;
    }
    uint32_t id = ++d->last_event_id;
    uint8_t *p = d->ring[(id - 1) % d->cfg.ring_size];
    memset(p, 0, PROBE_LEN);
    put_u32(p, id);
    put_u32(p + 4, (uint32_t)tick);
    for (int j = 0; j < 6; j++)
        put_u32(p + 8 + 4 * j, d->cfg.counts[j]);
    put_u16(p + 32, F_PROBE_CONTACT);
    send_prio(d, T_PROBE_EVENT, p, PROBE_LEN, 0);
    if (d->cfg.probe_count && id - d->cfg.events_issued == d->cfg.probe_count)
        note("probes-done");
}

static int event_held(const struct device *d, uint32_t id)
{
    return id > d->cfg.events_issued && id <= d->last_event_id &&
           d->last_event_id - id < d->cfg.ring_size;
}

/* Section 11.3. */
static void handle_resend(struct device *d, uint8_t seq, const uint8_t *p)
{
    uint32_t first = get_u32(p);
    uint16_t count = get_u16(p + 4);
    if (count == 0) {
        send_ack(d, seq, T_RESEND_EVENTS);
        return;
    }
    uint64_t last = (uint64_t)first + count - 1;
    if (last > 0xFFFFFFFFull)
        last = 0xFFFFFFFFull;
    int gone = 0;
    for (uint64_t id = first; id <= last; id++) {
        if (id == 0 || id > d->last_event_id)
            continue; /* not issued: neither sent nor an error */
        if (!event_held(d, (uint32_t)id)) {
            gone = 1;
            continue;
        }
        uint8_t replay[PROBE_LEN];
        memcpy(replay, d->ring[(id - 1) % d->cfg.ring_size], PROBE_LEN);
        put_u16(replay + 32, (uint16_t)(get_u16(replay + 32) | F_REPLAY));
        send_prio(d, T_PROBE_EVENT, replay, PROBE_LEN, 0);
    }
    if (gone)
        send_nak(d, seq, T_RESEND_EVENTS, E_EVENT_GONE);
    else
        send_ack(d, seq, T_RESEND_EVENTS);
}

static void handle_start(struct device *d, uint8_t seq, const uint8_t *p)
{
    uint16_t rate = get_u16(p);
    if (rate == 0 || rate > d->cfg.max_rate_hz) {
        send_nak(d, seq, T_START_STREAM, E_BAD_ARGUMENT);
        return;
    }
    if (d->cfg.fault) {
        send_nak(d, seq, T_START_STREAM, E_NOT_ALLOWED);
        send_status(d); /* section 7: so that the host can report the fault */
        return;
    }
    uint64_t now = now_ticks(d);
    int was_streaming = d->streaming;
    if (!was_streaming || rate != d->rate_hz) {
        d->rate_hz = rate;
        d->period = ((uint64_t)d->cfg.clock_hz + rate / 2u) / rate;
        d->next_sample = now + d->period;
    }
    if (!was_streaming)
        d->next_status = now + d->cfg.clock_hz;
    d->streaming = 1;
    send_ack(d, seq, T_START_STREAM);
    if (!was_streaming)
        send_status(d);
    if (!d->probe_armed && d->cfg.probe_ms && d->last_event_id != UINT32_MAX) {
        d->probe_armed = 1;
        d->next_probe = now + d->probe_period;
    }
}

/* Section 7 STOP_STREAM, also on a disconnect: the stream's pending overrun flag goes too. */
static void stop_streaming(struct device *d)
{
    struct msg m;
    d->streaming = 0;
    d->overrun_pending = 0;
    while (pop(&d->samples, &m))
        ; /* latched before STOP_STREAM: none may follow its ACK */
}

/* Section 9: every valid command frame gets exactly one ACK or NAK. */
static void dispatch(struct device *d, uint8_t seq, uint8_t type, const uint8_t *p)
{
    switch (type) {
    case T_IDENTIFY:
        send_identify_reply(d);
        send_ack(d, seq, type);
        break;
    case T_START_STREAM:
        handle_start(d, seq, p);
        break;
    case T_STOP_STREAM: {
        int was_streaming = d->streaming;
        stop_streaming(d);
        send_ack(d, seq, type);
        if (was_streaming)
            send_status(d);
        break;
    }
    case T_GET_CLOCK: {
        uint8_t c[9] = {seq};
        send_prio(d, T_CLOCK, c, 9, 1);
        send_ack(d, seq, type);
        break;
    }
    case T_PING:
        send_ack(d, seq, type);
        break;
    case T_RESEND_EVENTS:
        handle_resend(d, seq, p);
        break;
    default: /* section 9 rule 6: a device-to-host type (an echo) is never answered */
        d->rxc.ignored++;
        break;
    }
}

static void rx_discard(struct device *d, size_t n)
{
    memmove(d->rx, d->rx + n, d->rx_n - n);
    d->rx_n -= n;
}

/* Section 6, steps 1..6, run until the decoder has to wait for data. */
static void rx_run(struct device *d)
{
    for (;;) {
        size_t skip = 0;
        while (skip < d->rx_n && d->rx[skip] != SYNC)
            skip++;
        d->rxc.bytes_discarded += skip;
        rx_discard(d, skip);
        if (d->rx_n < 2)
            return;
        uint8_t len = d->rx[1];
        if (len > MAX_LEN) {
            d->rxc.length_errors++;
            d->rxc.bytes_discarded++;
            rx_discard(d, 1);
            continue;
        }
        if (d->rx_n < (size_t)len + 6)
            return;
        uint16_t stored = get_u16(d->rx + 4 + len);
        if (crc16(d->rx + 1, (size_t)len + 3) != stored) {
            d->rxc.crc_errors++;
            d->rxc.bytes_discarded++;
            rx_discard(d, 1);
            continue;
        }
        uint8_t seq = d->rx[2], type = d->rx[3];
        uint8_t payload[MAX_LEN];
        memcpy(payload, d->rx + 4, len);
        rx_discard(d, (size_t)len + 6);
        if (d->rx_expect_valid && seq != d->rx_expect)
            d->rxc.sequence_gaps += (uint8_t)(seq - d->rx_expect);
        d->rx_expect = (uint8_t)(seq + 1);
        d->rx_expect_valid = 1;
        int want = catalogue_len(type);
        if (want < 0) {
            d->rxc.unknown_types++;
            d->rxc.bytes_discarded += (unsigned long)len + 6;
            if (type >= 0x80)
                send_nak(d, seq, type, E_UNKNOWN_COMMAND);
            else
                d->rxc.ignored++;
        } else if (want != len) {
            d->rxc.length_errors++;
            d->rxc.bytes_discarded += (unsigned long)len + 6;
        } else {
            d->rxc.frames++;
            dispatch(d, seq, type, payload);
        }
    }
}

static void rx_feed(struct device *d, const uint8_t *data, size_t n, uint64_t tick)
{
    d->rxc.bytes_received += n;
    d->rx_last_tick = tick;
    for (size_t i = 0; i < n; i++) {
        /* A buffer starting with SYNC and LEN <= 64 resolves by 70 bytes, so there is room. */
        d->rx[d->rx_n++] = data[i];
        rx_run(d);
    }
}

/* Section 6 idle rule. */
static void rx_idle(struct device *d, uint64_t now)
{
    if (d->rx_n == 0 || now - d->rx_last_tick < ms_to_ticks(d, T_IDLE_MS))
        return;
    while (d->rx_n > 0) {
        d->rxc.expired++;
        note("expired");
        d->rxc.bytes_discarded++;
        rx_discard(d, 1);
        rx_run(d);
    }
}

static void rx_reset(struct device *d)
{
    d->rx_n = 0;
    d->rx_expect_valid = 0;
}

/* Host closed the port (the pty's DTR): stop streaming, forget what it will never read. */
static void on_disconnect(struct device *d)
{
    struct msg m;
    stop_streaming(d);
    while (pop(&d->prio, &m))
        ;
    d->skips = 0;
    d->wire_len = d->wire_off = 0;
    d->connected = 0;
    rx_reset(d);
}

/* The --lose-every fault: the frame has its SEQ, like a frame corrupted on the line. */
static int lost_on_the_wire(const struct device *d, const struct msg *m)
{
    return d->cfg.lose_every && m->type == T_PROBE_EVENT &&
           !(get_u16(m->payload + 32) & F_REPLAY) && get_u32(m->payload) % d->cfg.lose_every == 0;
}

static void transmit(struct device *d)
{
    while (d->connected) {
        if (d->wire_off == d->wire_len) {
            struct msg m;
            if (pop(&d->prio, &m)) {
                d->tx_seq = (uint8_t)(d->tx_seq + m.skipped);
            } else if (pop(&d->samples, &m)) {
                d->tx_seq = (uint8_t)(d->tx_seq + d->skips); /* discards after the last one */
                d->skips = 0;
            } else {
                return;
            }
            if (m.type == T_SAMPLE && d->overrun_pending) {
                put_u16(m.payload + 28, (uint16_t)(get_u16(m.payload + 28) | F_SAMPLE_OVERRUN));
                d->overrun_pending = 0;
            }
            if (m.latch_clock)
                put_u64(m.payload + 1, now_ticks(d));
            d->wire_len = encode_frame(d->wire, d->tx_seq++, m.type, m.payload, m.len);
            d->wire_off = 0;
            d->tx_frames++;
            if (lost_on_the_wire(d, &m)) {
                d->wire_len = 0;
                continue;
            }
        }
        ssize_t w = write(d->fd, d->wire + d->wire_off, d->wire_len - d->wire_off);
        if (w < 0) {
            if (errno == EIO)
                on_disconnect(d);
            return;
        }
        d->wire_off += (size_t)w;
    }
}

/* Whether the probe timer still has triggers to fire (--probe-count counts this process's). */
static int probes_due(const struct device *d)
{
    return d->probe_armed && (d->cfg.probe_count == 0 ||
                              d->last_event_id - d->cfg.events_issued < d->cfg.probe_count);
}

static void run_timers(struct device *d, uint64_t now)
{
    if (d->streaming) {
        while (d->next_sample <= now) {
            emit_sample(d, d->next_sample);
            d->next_sample += d->period;
        }
        if (d->next_status <= now) {
            send_status(d);
            d->next_status += d->cfg.clock_hz;
            if (d->next_status <= now)
                d->next_status = now + d->cfg.clock_hz;
        }
    }
    while (probes_due(d) && d->next_probe <= now) {
        fire_probe(d, d->next_probe);
        d->next_probe += d->probe_period;
    }
}

static uint64_t earliest(uint64_t a, uint64_t b) { return a < b ? a : b; }

/* Milliseconds until the next timer is due, rounded up, at most 100. */
static int poll_timeout_ms(const struct device *d, uint64_t now)
{
    uint64_t due = now + ms_to_ticks(d, 100);
    if (d->streaming)
        due = earliest(due, earliest(d->next_sample, d->next_status));
    if (probes_due(d))
        due = earliest(due, d->next_probe);
    if (d->rx_n)
        due = earliest(due, d->rx_last_tick + ms_to_ticks(d, T_IDLE_MS));
    if (due <= now)
        return 0;
    return (int)(((due - now) * 1000u + d->cfg.clock_hz - 1) / d->cfg.clock_hz);
}

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static void service_port(struct device *d, int timeout_ms)
{
    int want_out = d->wire_off < d->wire_len || d->prio.count || d->samples.count;
    struct pollfd p = {d->fd, (short)(POLLIN | (want_out ? POLLOUT : 0)), 0};
    int r = poll(&p, 1, d->connected ? timeout_ms : 0);
    if (r < 0)
        return; /* EINTR: the main loop re-checks the stop flag */
    if (p.revents & (POLLHUP | POLLERR)) {
        if (d->connected)
            on_disconnect(d);
        sleep_ms(timeout_ms < 5 ? timeout_ms : 5);
        return;
    }
    if (!d->connected) {
        d->connected = 1;
        rx_reset(d);
    }
    if (p.revents & POLLIN) {
        uint8_t buf[256];
        ssize_t n = read(d->fd, buf, sizeof buf);
        if (n > 0)
            rx_feed(d, buf, (size_t)n, now_ticks(d));
        else if (n < 0 && errno == EIO)
            on_disconnect(d);
    }
}

static int open_pty(void)
{
    int fd = posix_openpt(O_RDWR | O_NOCTTY);
    if (fd < 0 || grantpt(fd) != 0 || unlockpt(fd) != 0)
        die("cannot create a pseudo-terminal");
    struct termios t;
    if (tcgetattr(fd, &t) != 0)
        die("tcgetattr failed on the pseudo-terminal");
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB);
    t.c_cflag |= CS8;
    t.c_cc[VMIN] = 1;
    t.c_cc[VTIME] = 0;
    if (tcsetattr(fd, TCSANOW, &t) != 0)
        die("cannot put the pseudo-terminal in raw mode");
    if (fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK) != 0)
        die("cannot make the pseudo-terminal non-blocking");
    return fd;
}

/* The spec's own check values (sections 4 and 18): refuse to run with a broken encoder. */
static void self_test(void)
{
    uint8_t frame[MAX_FRAME];
    static const uint8_t ping[6] = {0xa5, 0x00, 0x04, 0x85, 0x75, 0xc1};
    if (crc16((const uint8_t *)"123456789", 9) != 0x29B1)
        die("CRC self-test failed: CRC(\"123456789\") != 0x29B1");
    if (encode_frame(frame, 4, T_PING, NULL, 0) != 6 || memcmp(frame, ping, 6) != 0)
        die("encoder self-test failed: PING SEQ 4 != a5 00 04 85 75 c1");
}

static void parse_list(const char *arg, double *out, int n, const char *opt)
{
    char *end;
    for (int i = 0; i < n; i++) {
        out[i] = strtod(arg, &end);
        if (end == arg || (i < n - 1 && *end != ',') || (i == n - 1 && *end != '\0')) {
            fprintf(stderr, "spec_device: %s needs %d comma-separated numbers\n", opt, n);
            exit(2);
        }
        arg = end + 1;
    }
}

static double parse_number(const char *arg, const char *opt, double lo, double hi)
{
    char *end;
    double v = strtod(arg, &end);
    if (end == arg || *end != '\0' || v < lo || v > hi) {
        fprintf(stderr, "spec_device: %s must be a number in %.0f..%.0f\n", opt, lo, hi);
        exit(2);
    }
    return v;
}

static const char USAGE[] =
    "usage: spec_device [--counts c1,..,c6 | --deg d1,..,d6] [--cpr n | --cpr n1,..,n6]\n"
    "  [--clock-hz n] [--max-rate n] [--serial s] [--boot-id n] [--fw a,b,c]\n"
    "  [--probe-ms n] [--probe-count n] [--ring n] [--uptime-s x] [--fault code]\n"
    "  [--lifetime-s x] [--lose-every n] [--prio-room n] [--events-issued n]\n";

static void parse_args(struct config *c, int argc, char **argv)
{
    double v[6];
    for (int j = 0; j < 6; j++)
        c->cpr[j] = 1u << 24;
    c->clock_hz = 2000000;
    c->max_rate_hz = 1000;
    c->boot_id = (uint32_t)time(NULL) ^ ((uint32_t)getpid() << 16);
    strncpy(c->serial, "SPEC-DEVICE-1", sizeof c->serial);
    c->fw[0] = 1;
    c->ring_size = 256;
    c->lifetime_s = 120;
    c->prio_room = PRIO_CAPACITY;
    for (int i = 1; i < argc; i++) {
        const char *opt = argv[i];
        if (i + 1 >= argc) {
            fputs(USAGE, stderr);
            exit(2);
        }
        const char *arg = argv[++i];
        if (!strcmp(opt, "--counts")) {
            parse_list(arg, v, 6, opt);
            for (int j = 0; j < 6; j++)
                c->counts[j] = (uint32_t)v[j];
            c->pose_in_deg = 0;
        } else if (!strcmp(opt, "--deg")) {
            parse_list(arg, c->deg, 6, opt);
            c->pose_in_deg = 1;
        } else if (!strcmp(opt, "--cpr")) {
            if (strchr(arg, ','))
                parse_list(arg, v, 6, opt);
            else
                for (int j = 0; j < 6; j++)
                    v[j] = parse_number(arg, opt, 1, 4294967295.0);
            for (int j = 0; j < 6; j++)
                c->cpr[j] = (uint32_t)v[j];
        } else if (!strcmp(opt, "--clock-hz")) {
            c->clock_hz = (uint32_t)parse_number(arg, opt, 1000, 4294967295.0);
        } else if (!strcmp(opt, "--max-rate")) {
            c->max_rate_hz = (uint16_t)parse_number(arg, opt, 1, 65535);
        } else if (!strcmp(opt, "--serial")) {
            size_t n = strlen(arg);
            if (n > 16)
                die("--serial is at most 16 characters");
            for (size_t k = 0; k < n; k++)
                if (arg[k] < 0x20 || arg[k] > 0x7E)
                    die("--serial must be printable ASCII");
            memset(c->serial, 0, sizeof c->serial);
            memcpy(c->serial, arg, n);
        } else if (!strcmp(opt, "--boot-id")) {
            c->boot_id = (uint32_t)parse_number(arg, opt, 0, 4294967295.0);
        } else if (!strcmp(opt, "--fw")) {
            double fw[3];
            parse_list(arg, fw, 3, opt);
            for (int k = 0; k < 3; k++)
                c->fw[k] = (uint8_t)fw[k];
        } else if (!strcmp(opt, "--probe-ms")) {
            c->probe_ms = (uint32_t)parse_number(arg, opt, 0, 3600000);
        } else if (!strcmp(opt, "--probe-count")) {
            c->probe_count = (uint32_t)parse_number(arg, opt, 0, 4294967295.0);
        } else if (!strcmp(opt, "--ring")) {
            c->ring_size = (uint32_t)parse_number(arg, opt, 1, 65536);
        } else if (!strcmp(opt, "--uptime-s")) {
            c->uptime_s = parse_number(arg, opt, 0, 1e9);
        } else if (!strcmp(opt, "--fault")) {
            c->fault = (uint16_t)parse_number(arg, opt, 0, 65535);
        } else if (!strcmp(opt, "--lose-every")) {
            c->lose_every = (uint32_t)parse_number(arg, opt, 0, 4294967295.0);
        } else if (!strcmp(opt, "--prio-room")) {
            c->prio_room = (uint32_t)parse_number(arg, opt, 16, PRIO_CAPACITY);
        } else if (!strcmp(opt, "--events-issued")) {
            c->events_issued = (uint32_t)parse_number(arg, opt, 0, 4294967295.0);
        } else if (!strcmp(opt, "--lifetime-s")) {
            c->lifetime_s = parse_number(arg, opt, 0.1, 86400);
        } else {
            fputs(USAGE, stderr);
            exit(2);
        }
    }
    if (c->max_rate_hz > c->clock_hz)
        die("--max-rate cannot exceed --clock-hz (the period would be 0 ticks)");
    for (int j = 0; j < 6; j++) {
        if (c->pose_in_deg) {
            double x = c->deg[j] / 360.0 * (double)c->cpr[j];
            long long k = (long long)(x >= 0 ? x + 0.5 : x - 0.5) % (long long)c->cpr[j];
            c->counts[j] = (uint32_t)(k < 0 ? k + (long long)c->cpr[j] : k);
        }
        if (c->counts[j] >= c->cpr[j])
            die("every count must be in 0 .. counts_per_rev-1");
    }
}

int main(int argc, char **argv)
{
    static struct msg prio_items[PRIO_CAPACITY], sample_items[SAMPLE_CAPACITY];
    static struct device d;
    self_test();
    parse_args(&d.cfg, argc, argv);
    d.prio = (struct queue){prio_items, PRIO_CAPACITY, 0, 0};
    d.samples = (struct queue){sample_items, SAMPLE_CAPACITY, 0, 0};
    d.ring = calloc(d.cfg.ring_size, PROBE_LEN);
    if (!d.ring)
        die("out of memory for the event ring");
    d.probe_period = ms_to_ticks(&d, d.cfg.probe_ms);
    d.last_event_id = d.cfg.events_issued;
    d.uptime_ticks = (uint64_t)(d.cfg.uptime_s * (double)d.cfg.clock_hz);
    clock_gettime(CLOCK_MONOTONIC, &d.t0);
    d.fd = open_pty();

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    printf("PTY %s\n", ptsname(d.fd));
    fflush(stdout);

    uint64_t end = d.uptime_ticks + (uint64_t)(d.cfg.lifetime_s * (double)d.cfg.clock_hz);
    while (!g_stop) {
        uint64_t now = now_ticks(&d);
        if (now >= end)
            break;
        run_timers(&d, now);
        rx_idle(&d, now);
        transmit(&d);
        service_port(&d, poll_timeout_ms(&d, now_ticks(&d)));
        transmit(&d);
    }
    printf("STATS rx_frames=%lu bytes_received=%lu bytes_discarded=%lu crc_errors=%lu "
           "length_errors=%lu unknown_types=%lu sequence_gaps=%lu expired=%lu ignored=%lu "
           "tx_frames=%lu tx_lost=%lu overruns=%lu events=%lu\n",
           d.rxc.frames, d.rxc.bytes_received, d.rxc.bytes_discarded, d.rxc.crc_errors,
           d.rxc.length_errors, d.rxc.unknown_types, d.rxc.sequence_gaps, d.rxc.expired,
           d.rxc.ignored, d.tx_frames, d.tx_lost, (unsigned long)d.overruns,
           (unsigned long)d.last_event_id);
    fflush(stdout);
    free(d.ring);
    return 0;
}
