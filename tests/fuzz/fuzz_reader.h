/*
 * The fuzz targets' one reader of the input bytes (fuzz_runtime.c, fuzz_contract.c): a byte at a
 * time, or a block of bytes, zeros once the input runs out.
 */
#ifndef FUZZ_READER_H
#define FUZZ_READER_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    const uint8_t *p;
    size_t n;
} fz_reader;

static uint8_t fz_byte(fz_reader *r)
{
    if (r->n == 0U) {
        return 0U;
    }
    r->n -= 1U;
    return *r->p++;
}

/* Copy len bytes from the input; zeros once it runs out. */
static void fz_bytes(fz_reader *r, void *dst, size_t len)
{
    size_t take = (len < r->n) ? len : r->n;
    (void)memset(dst, 0, len);
    if (take > 0U) {
        (void)memcpy(dst, r->p, take);
    }
    r->p += take;
    r->n -= take;
}

#endif /* FUZZ_READER_H */
