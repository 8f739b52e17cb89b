/* CAN frames over semihosting files (can_semihost.h). */
#include "can_semihost.h"

#include "semihosting.h"

#define IN_RECORDS 64u   /* records read per SYS_READ */
#define OUT_RECORDS 256u /* records buffered for gs_frames.out; written out at half (see note_tick) */
#define ID_EXTENDED 0x80000000u

typedef struct {
    bool opened; /* cs_open ran (everything here starts zero: .bss, no 5 kB of .data in flash) */
    int in;      /* host handles, -1: could not be opened */
    int out;
    int status;
    bool paced;
    bool in_end;     /* gs_frames.in exhausted: what is left in `inbuf` is all there is */
    bool in_cut;     /* the file ended inside a record: malformed once the whole ones are used */
    uint32_t tick;   /* the core's tick (cs_note_tick) */
    unsigned in_len; /* bytes in inbuf */
    unsigned in_pos; /* next record in inbuf */
    unsigned out_len;
    uint8_t inbuf[IN_RECORDS * CS_RECORD_SIZE];
    uint8_t outbuf[OUT_RECORDS * CS_RECORD_SIZE];
} cs_files;

/* The board's peripheral state (here: two host files), the one kind of global a board keeps. */
static cs_files g_cs;

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void fail(int status)
{
    if (g_cs.status == CS_OK) {
        g_cs.status = status; /* the first error is the one worth reporting */
    }
}

int cs_open(bool paced)
{
    g_cs.opened = true;
    g_cs.paced = paced;
    g_cs.in = sh_open("gs_frames.in", SH_MODE_RB);
    g_cs.out = sh_open("gs_frames.out", SH_MODE_WB);
    g_cs.in_end = false;
    g_cs.status = (g_cs.in < 0 || g_cs.out < 0) ? CS_IO_ERROR : CS_OK;
    return g_cs.status;
}

int cs_status(void)
{
    return g_cs.opened ? g_cs.status : CS_IO_ERROR;
}

int cs_flush(void)
{
    if (!g_cs.opened) {
        return CS_IO_ERROR;
    }
    if (g_cs.out_len > 0u) {
        if (g_cs.out < 0 || sh_write(g_cs.out, g_cs.outbuf, g_cs.out_len) != 0u) {
            fail(CS_IO_ERROR);
        }
        g_cs.out_len = 0u;
    }
    return g_cs.status == CS_IO_ERROR ? CS_IO_ERROR : CS_OK;
}

/* One record at the end of the output buffer (flushed first when full). */
static bool put_record(const gs_frame *f, uint8_t flags)
{
    uint8_t *r;
    uint32_t id = f->id | ((f->flags & GS_FRAME_EXTENDED) != 0u ? ID_EXTENDED : 0u);
    unsigned i;
    if (f->len > 8u || (f->flags & GS_FRAME_FD) != 0u) {
        return false; /* the record holds classic frames only */
    }
    if (g_cs.out_len + CS_RECORD_SIZE > sizeof g_cs.outbuf) {
        (void)cs_flush();
    }
    if (!g_cs.opened || g_cs.status == CS_IO_ERROR) {
        return false;
    }
    r = &g_cs.outbuf[g_cs.out_len];
    r[0] = (uint8_t)id;
    r[1] = (uint8_t)(id >> 8);
    r[2] = (uint8_t)(id >> 16);
    r[3] = (uint8_t)(id >> 24);
    r[4] = f->len;
    r[5] = flags;
    r[6] = (uint8_t)g_cs.tick;
    r[7] = (uint8_t)(g_cs.tick >> 8);
    for (i = 0u; i < 8u; i++) {
        r[8u + i] = i < f->len ? f->data[i] : 0u;
    }
    g_cs.out_len += CS_RECORD_SIZE;
    return true;
}

bool cs_tx(const gs_frame *f)
{
    return put_record(f, CS_FLAG_TX);
}

void cs_note_tick(uint32_t tick)
{
    g_cs.tick = tick;
    if (g_cs.out_len >= sizeof g_cs.outbuf / 2u) {
        (void)cs_flush();
    }
}

/* Refill inbuf when every record in it was taken; false when nothing is left. */
static bool fill(void)
{
    unsigned missing;
    if (g_cs.in_pos < g_cs.in_len) {
        return true;
    }
    if (g_cs.in_cut) {
        fail(CS_MALFORMED);
        return false;
    }
    if (!g_cs.opened || g_cs.in_end || g_cs.status != CS_OK) {
        return false;
    }
    missing = sh_read(g_cs.in, g_cs.inbuf, (unsigned)sizeof g_cs.inbuf);
    if (missing > sizeof g_cs.inbuf) {
        fail(CS_IO_ERROR); /* SYS_READ returns -1 (as unsigned: huge) on a host error */
        return false;
    }
    g_cs.in_len = (unsigned)sizeof g_cs.inbuf - missing;
    g_cs.in_pos = 0u;
    if (missing > 0u) {
        g_cs.in_end = true; /* a short read is the end of the file */
    }
    if (g_cs.in_len % CS_RECORD_SIZE != 0u) {
        /* the file is not a whole number of records: use the whole ones, then say malformed */
        g_cs.in_len -= g_cs.in_len % CS_RECORD_SIZE;
        g_cs.in_cut = true;
    }
    if (g_cs.in_len == 0u) {
        if (g_cs.in_cut) {
            fail(CS_MALFORMED); /* nothing whole was left before the cut */
        }
        return false;
    }
    return true;
}

int cs_rx(gs_frame *f)
{
    const uint8_t *r;
    uint32_t id;
    uint16_t ahead;
    unsigned i;
    if (!fill()) {
        return -1;
    }
    r = &g_cs.inbuf[g_cs.in_pos];
    /* how far the record's tick is ahead of the core's, modulo 2^16 (below 2^15: ahead) */
    ahead = (uint16_t)((unsigned)r[6] | ((unsigned)r[7] << 8));
    ahead = (uint16_t)(ahead - (uint16_t)g_cs.tick);
    if (g_cs.paced && ahead != 0u && ahead < 0x8000u) {
        return 0; /* a later tick's frame: not on the bus yet */
    }
    id = get_u32(r);
    /* dlc 0..8, no flag but rx (the input is what the bus sends the controller), an 11-bit id
     * unless bit 31 says extended, nothing in bits 29..30 */
    if (r[4] > 8u || r[5] != 0u || (id & 0x60000000u) != 0u ||
        ((id & ID_EXTENDED) == 0u && id > GS_FRAME_STD_MASK)) {
        fail(CS_MALFORMED);
        return -1;
    }
    f->id = id & GS_FRAME_EXT_MASK;
    f->flags = (uint8_t)((id & ID_EXTENDED) != 0u ? GS_FRAME_EXTENDED : 0u);
    f->len = r[4];
    for (i = 0u; i < 8u; i++) {
        f->data[i] = r[8u + i];
    }
    g_cs.in_pos += CS_RECORD_SIZE;
    (void)put_record(f, 0u); /* the echo: the bus log shows the frame where it was consumed */
    return 1;
}
