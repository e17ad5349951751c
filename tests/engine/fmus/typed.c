/* Every variable type as input, output and parameter: each output a simple function of its
 * input, a parameter and the number of completed steps k (or the time t, s). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "framework.h"

int model_instantiate(Instance *m) { return OK; }

void model_outputs(Instance *m) {
    long k = m->steps;
    V(real_out).f = V(real_gain).f * V(real_in).f + m->time;
    V(int_out).i = V(int_in).i + V(int_offset).i * k;
    V(bool_out).i = V(bool_in).i != (m->time >= 0.5);
    V(enum_out).i = V(enum_in).i % 3 + 1;
    char *text = malloc(strlen(V(str_prefix).s) + V(str_in).n + 24);
    sprintf(text, "%s%s%ld", V(str_prefix).s, V(str_in).s, k); /* prefix, input, k */
    set_text(&V(str_out), text);
    free(text);
#if FMI_VERSION == 3
    V(f32_out).f = (double)(float)(1.5 * V(f32_in).f + (float)m->time);
    V(i8_out).i = (int8_t)(V(i8_in).i - k);
    V(u8_out).i = (uint8_t)(V(u8_in).i + k);
    V(i16_out).i = V(i16_in).i - 3 * k;
    V(u16_out).i = V(u16_in).i + 3 * k;
    V(u32_out).i = V(u32_in).i + 1000 * k;
    V(i64_out).i = V(i64_in).i - 1000003 * k;
    V(u64_out).u = V(u64_in).u + (uint64_t)k;
    char reversed[256];
    size_t size = V(bin_in).n < sizeof reversed ? V(bin_in).n : sizeof reversed;
    for (size_t j = 0; j < size; j++) reversed[j] = V(bin_in).s[size - 1 - j];
    set_bytes(&V(bin_out), reversed, size);
    for (int j = 0; j < 3; j++) AT(vector_out, j).f = (j + 1) * m->time;
    for (int j = 0; j < 4; j++) AT(matrix_out, j).i = V(int_in).i * (j + 1);
#endif
}

int model_step(Instance *m, double t, double h) { return STEP_OK; }
