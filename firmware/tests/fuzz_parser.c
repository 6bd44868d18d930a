/* Fuzz target for the parser and the instruction handler.
 *
 * With libFuzzer (clang -fsanitize=fuzzer -DUSE_LIBFUZZER) the entry point is
 * LLVMFuzzerTestOneInput.  Without clang, main() runs a deterministic
 * random-stream driver for a bounded number of iterations (argv[1], seed argv[2]):
 * valid packets of every instruction, mutated, truncated, spliced with noise.
 * Run under ASan + UBSan; any overrun aborts.  Invariants checked on every run:
 * everything the board sends is a sequence of valid status packets, and the
 * control table keeps its ranges. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "../core/board.h"
#include "../host/virtual_board.h"

static virtual_board_t vb;
static uint8_t outbuf[VB_OUT_MAX];
static unsigned long replies_seen;

static void fail(const char *what)
{
    fprintf(stderr, "fuzz invariant broken: %s\n", what);
    abort();
}

static void check_output(void)
{
    static dxl_parser_t p;
    uint16_t n = vb_take_output(&vb, outbuf, sizeof outbuf);
    uint16_t packets = 0, end = 0;
    dxl_parser_reset(&p);
    for (uint16_t i = 0; i < n; i++) {
        dxl_parse_result_t r = dxl_parser_feed(&p, outbuf[i]);
        if (r == DXL_PARSE_DROPPED) fail("board sent a malformed packet");
        if (r == DXL_PARSE_PACKET) {
            if (p.body[0] != DXL_INST_STATUS || p.body_len < 2) fail("not a status packet");
            if (p.id > DXL_MAX_ID) fail("status ID out of range");
            packets++;
            end = (uint16_t)(i + 1);
        }
    }
    if (end != n) fail("trailing bytes after the last status packet");
    replies_seen += packets;
}

static void check_table(void)
{
    const uint8_t *t = vb.board.table;
    if (t[0] != 0xEC || t[1] != 0x13 || t[6] != 1) fail("read-only item changed");
    if (t[7] > DXL_MAX_ID || t[8] > 4 || t[9] > 254) fail("persistent item out of range");
    if (t[65] > 4 || t[68] > 2 || t[80] < 1 || t[80] > 250) fail("RAM item out of range");
    if (t[70] || t[135]) fail("reserved byte written");
}

static void run_stream(const uint8_t *data, size_t len, uint32_t *now)
{
    /* Feed in uneven chunks with time passing, as a bus would deliver them. */
    size_t i = 0;
    while (i < len) {
        size_t chunk = 1u + (data[i] % 61u);
        if (chunk > len - i) chunk = len - i;
        *now += data[i] & 7u;
        vb_set_button(&vb, data[i] & 1u);
        vb_feed(&vb, data + i, chunk, *now);
        check_output();
        i += chunk;
    }
    check_table();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t len);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t len)
{
    uint32_t now = 0;
    vb_init(&vb, 0, 0, now);
    run_stream(data, len, &now);
    return 0;
}

#ifndef USE_LIBFUZZER
static unsigned long packets_seen;
static uint32_t rng = 2463534242u;
static uint32_t rnd(void)
{
    rng ^= rng << 13; rng ^= rng >> 17; rng ^= rng << 5;
    return rng;
}

/* The xorshift state of a seed: one state per seed (x -> x * odd and the XOR are bijections),
 * never the 0 xorshift cannot leave (the one seed that would give it gets seed 0's state's
 * neighbour).  Not seed | 1, which gave seeds 2 and 3 one run. */
static uint32_t seed_state(uint32_t seed)
{
    uint32_t state = (seed * 2654435761u) ^ 2463534242u;
    return state ? state : 1u;
}

static const uint8_t insts[] = {0x01, 0x02, 0x03, 0x06, 0x08, 0x82, 0x83, 0x92, 0x93,
                                0x55, 0x04, 0x05, 0x10, 0x8A};

/* One instruction packet, mostly well-formed, sometimes damaged. */
static size_t make_packet(uint8_t *out, size_t cap)
{
    static uint8_t params[400];
    uint8_t inst = insts[rnd() % sizeof insts];
    uint32_t pick = rnd() % 4;
    uint8_t id = pick == 0 ? 0xFE : pick == 1 ? vb.board.table[7] : (uint8_t)rnd();
    uint16_t n = (uint16_t)(rnd() % 8 == 0 ? rnd() % 400 : rnd() % 24);
    for (uint16_t i = 0; i < n; i++) params[i] = (uint8_t)(rnd() % 3 ? rnd() % 140 : rnd());
    if (n >= 4 && rnd() % 2) { params[2] = (uint8_t)(1 + rnd() % 6); params[3] = 0; }
    if (n >= 2 && rnd() % 4 == 0) { params[0] = 0xFF; params[1] = 0xFF; if (n > 2) params[2] = 0xFD; }
    size_t len = dxl_encode(out, (uint16_t)cap, id, inst, 0, 0, params, n);
    if (len == 0) return 0;
    switch (rnd() % 8) {
    case 0: out[rnd() % len] ^= (uint8_t)(1u << (rnd() % 8)); break;  /* bit flip */
    case 1: len = rnd() % len; break;                                /* truncated */
    case 2: out[5] = (uint8_t)rnd(); out[6] = (uint8_t)(rnd() % 3); break;  /* bad LEN */
    default: break;
    }
    return len;
}

static int round_trip(void)
{
    static uint8_t params[300], pkt[420], body[320];
    uint16_t n = (uint16_t)(rnd() % 300);
    for (uint16_t i = 0; i < n; i++) params[i] = (uint8_t)(rnd() % 2 ? 0xFF - rnd() % 3 : rnd());
    uint8_t id = (uint8_t)(rnd() % 253), inst = (uint8_t)rnd(), got_id = 0;
    uint16_t len = dxl_encode(pkt, sizeof pkt, id, inst, 0, 0, params, n);
    if (!len) return 1;
    int body_len = vb_decode(pkt, len, &got_id, body, sizeof body);
    return body_len == n + 1 && got_id == id && body[0] == inst && memcmp(body + 1, params, n) == 0;
}

int main(int argc, char **argv)
{
    unsigned long iterations = argc > 1 ? strtoul(argv[1], 0, 10) : 20000ul;
    if (argc > 2) rng = seed_state((uint32_t)strtoul(argv[2], 0, 10));
    static uint8_t stream[4096];
    unsigned long bytes = 0;
    for (unsigned long it = 0; it < iterations; it++) {
        size_t len = 0;
        uint32_t parts = 1 + rnd() % 6;
        for (uint32_t k = 0; k < parts && len < sizeof stream - 512; k++) {
            if (rnd() % 5 == 0) {
                size_t noise = rnd() % 40;
                for (size_t i = 0; i < noise; i++) stream[len++] = (uint8_t)(rnd() % 4 ? rnd() : 0xFF);
            } else {
                len += make_packet(stream + len, sizeof stream - len);
            }
        }
        if (it % 64 == 0) {
            uint32_t now = 0;
            packets_seen += vb.board.packets;
            vb_init(&vb, 0, 0, now);
        }
        uint32_t now = vb.now_ms;
        run_stream(stream, len, &now);
        if (!round_trip()) fail("encode/decode round trip");
        bytes += len;
    }
    packets_seen += vb.board.packets;
    printf("fuzz: %lu streams, %lu bytes, %lu valid packets parsed, %lu replies checked\n",
           iterations, bytes, packets_seen, replies_seen);
    printf("%lu passed, 0 failed\n", iterations);
    return 0;
}
#endif
