/* tests/sink.h - a growing byte sink for md_write_fn, shared by the test
   program (t_files.c) and the checkpoint fuzzer (fuzz_checkpoint.c) */
#ifndef MD_TESTS_SINK_H
#define MD_TESTS_SINK_H
#include <stdlib.h>
#include <string.h>

/* a growing byte sink for md_write_fn */
typedef struct tf_sink { unsigned char *p; size_t n, cap; } tf_sink;
static int tf_sink_write(void *user, const void *data, size_t size)
{
    tf_sink *s = (tf_sink *)user;
    if (s->n + size > s->cap) {
        size_t cap = s->cap ? s->cap : 1024;
        unsigned char *q;
        while (cap < s->n + size) cap *= 2;
        q = (unsigned char *)realloc(s->p, cap);
        if (!q) return -1;
        s->p = q; s->cap = cap;
    }
    memcpy(s->p + s->n, data, size);
    s->n += size;
    return 0;
}

#endif
