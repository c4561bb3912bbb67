/* skate_ros wearable frame decoder (skate_wearable.h). Portable C99: no heap, no libc beyond
 * <stdint.h> and <string.h>. */
#include "skate_wearable.h"

void skw_init(skw_decoder *d) { memset(d, 0, sizeof *d); }

void skw_forget_sequence(skw_decoder *d) { d->have_seq = 0; }

uint16_t skw_crc16(const uint8_t *data, uint32_t len)
{
    /* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor */
    uint16_t crc = 0xFFFFu;
    uint32_t i;
    int bit;
    for (i = 0; i < len; ++i) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (bit = 0; bit < 8; ++bit)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

int skw_cobs_decode(const uint8_t *in, uint32_t len, uint8_t *out, uint32_t cap)
{
    uint32_t i = 0, n = 0;
    while (i < len) {
        uint8_t code = in[i++];
        uint8_t k;
        if (code == 0)
            return -1;                        /* a zero never appears inside a packet */
        for (k = 1; k < code; ++k) {
            if (i >= len || n >= cap)
                return -1;                    /* the code runs past the packet */
            if (in[i] == 0)
                return -1;
            out[n++] = in[i++];
        }
        if (code != 0xFF && i < len) {        /* a group shorter than 254: a zero followed */
            if (n >= cap)
                return -1;
            out[n++] = 0;
        }
    }
    return (int)n;
}

static uint16_t le16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }

static int accept(skw_decoder *d, const uint8_t *f, uint32_t len, skw_frame *out)
{
    uint16_t seq, diff;
    if (len != SKW_FRAME_SIZE) { d->length_errors++; return SKW_ERR_LENGTH; }
    if (le16(f + 12) != skw_crc16(f, 12)) { d->crc_errors++; return SKW_ERR_CRC; }
    if (f[0] != 'S' || f[1] != 'K') { d->magic_errors++; return SKW_ERR_MAGIC; }
    if (f[2] != SKW_VERSION) { d->version_errors++; return SKW_ERR_VERSION; }
    if (f[5] > SKW_STALE) { d->field_errors++; return SKW_ERR_FIELD; }
    seq = le16(f + 3);
    diff = (uint16_t)(d->last_seq - seq);     /* how far behind the last one, mod 2^16 */
    if (d->have_seq && diff <= SKW_REORDER_WINDOW) { d->old_frames++; return SKW_OLD; }
    d->have_seq = 1;
    d->last_seq = seq;
    d->frames++;
    out->version = f[2];
    out->seq = seq;
    out->level = f[5];
    out->condition = f[6];
    out->time_to_wobble_cs = le16(f + 7);
    out->age_ms = le16(f + 9);
    out->flags = f[11];
    return SKW_FRAME;
}

int skw_feed(skw_decoder *d, uint8_t byte, skw_frame *out)
{
    uint8_t frame[SKW_ENCODED_MAX];
    int n;
    if (byte != 0) {
        if (d->len < SKW_ENCODED_MAX)
            d->buf[d->len++] = byte;
        else
            d->overflow = 1;
        return SKW_MORE;
    }
    if (d->overflow) {                        /* longer than any frame: noise or joined packets */
        d->overflow = 0;
        d->len = 0;
        d->length_errors++;
        return SKW_ERR_LENGTH;
    }
    if (d->len == 0)
        return SKW_EMPTY;
    n = skw_cobs_decode(d->buf, d->len, frame, sizeof frame);
    d->len = 0;
    if (n < 0) { d->cobs_errors++; return SKW_ERR_COBS; }
    return accept(d, frame, (uint32_t)n, out);
}

int skw_datagram(skw_decoder *d, const uint8_t *data, uint32_t len, skw_frame *out)
{
    return accept(d, data, len, out);
}

skw_pattern skw_buzz(uint8_t level)
{
    static const skw_pattern patterns[4] = {{0, 0}, {1, 80}, {3, 50}, {1, 500}};
    return patterns[level <= SKW_STALE ? level : SKW_ERROR];
}
