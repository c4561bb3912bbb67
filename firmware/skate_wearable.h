/* skate_ros wearable frame decoder: portable C99, no heap, only <stdint.h> and <string.h>.
 *
 * The frame (docs/WEARABLE.md, "The frame byte by byte"): 14 bytes, little-endian, ending in a
 * CRC-16/CCITT-FALSE of the first 12. On serial each frame is COBS-encoded and followed by a
 * 0x00 delimiter: feed the bytes one at a time to skw_feed(). A UDP datagram is one frame, not
 * COBS-encoded: give it whole to skw_datagram().
 *
 * Both return SKW_FRAME when `out` holds a new frame, SKW_MORE while a packet is incomplete,
 * and a negative status for a packet thrown away (each kind counted in the decoder). A frame
 * whose sequence number is not newer than the last accepted one (a duplicate, or reordered
 * within SKW_REORDER_WINDOW) gives SKW_OLD: never a level.
 */
#ifndef SKATE_WEARABLE_H
#define SKATE_WEARABLE_H

#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {   /* an Arduino sketch is C++; this decoder is compiled as C */
#endif

#define SKW_FRAME_SIZE 14u
#define SKW_ENCODED_MAX 15u          /* COBS of 14 bytes: one overhead byte */
#define SKW_VERSION 1u
#define SKW_NONE_U16 0xFFFFu         /* time to wobble / age: none or unknown */
#define SKW_FLAG_REPEAT 0x01u
#define SKW_REORDER_WINDOW 64u       /* older by at most this: reordered; by more: sender restart */
#define SKW_SILENCE_MS 500u          /* no valid frame this long: no protection */

enum skw_level { SKW_OK = 0, SKW_WARN = 1, SKW_ERROR = 2, SKW_STALE = 3 };

enum skw_status {
    SKW_MORE = 0,            /* byte taken, no packet complete yet */
    SKW_FRAME = 1,           /* a new valid frame in *out */
    SKW_EMPTY = 2,           /* a lone delimiter (idle line): nothing */
    SKW_ERR_COBS = -1,       /* the packet's COBS code bytes do not add up */
    SKW_ERR_LENGTH = -2,     /* decoded to other than 14 bytes (truncated, joined, noise) */
    SKW_ERR_CRC = -3,        /* the CRC does not match */
    SKW_ERR_MAGIC = -4,
    SKW_ERR_VERSION = -5,
    SKW_ERR_FIELD = -6,      /* a level above 3 */
    SKW_OLD = -7             /* duplicate or reordered: not newer than the last frame */
};

typedef struct {
    uint8_t version;
    uint16_t seq;
    uint8_t level;
    uint8_t condition;
    uint16_t time_to_wobble_cs;   /* 10 ms units, SKW_NONE_U16: not approaching */
    uint16_t age_ms;              /* SKW_NONE_U16: unknown */
    uint8_t flags;
} skw_frame;

typedef struct {
    uint8_t buf[SKW_ENCODED_MAX];
    uint8_t len;
    uint8_t overflow;         /* this packet outgrew buf: thrown away at its delimiter */
    uint8_t have_seq;
    uint16_t last_seq;
    uint32_t frames, cobs_errors, length_errors, crc_errors, magic_errors, version_errors,
             field_errors, old_frames;
} skw_decoder;

void skw_init(skw_decoder *d);
/* Forget the last sequence number (call after SKW_SILENCE_MS of silence: a restarted sender
 * is then taken whatever its numbers). */
void skw_forget_sequence(skw_decoder *d);
int skw_feed(skw_decoder *d, uint8_t byte, skw_frame *out);
int skw_datagram(skw_decoder *d, const uint8_t *data, uint32_t len, skw_frame *out);
/* The buzz for a level, as skate_ros/nodes/wearable_example.py drives it: `pulses` pulses of
 * `pulse_ms` each. STALE and silence share the long "no protection" pulse; an unknown level
 * buzzes as ERROR. */
typedef struct { uint8_t pulses; uint16_t pulse_ms; } skw_pattern;
skw_pattern skw_buzz(uint8_t level);
uint16_t skw_crc16(const uint8_t *data, uint32_t len);
/* COBS-decode `len` bytes (no delimiter) into `out` (room for `cap`); the decoded length, or
 * -1 if the code bytes are inconsistent or it does not fit. */
int skw_cobs_decode(const uint8_t *in, uint32_t len, uint8_t *out, uint32_t cap);

#ifdef __cplusplus
}
#endif

#endif
