/* A model's internal state (ModelInternal: what the FMU holds besides its FMI variables) is
 * declared once, as a list: the struct and the table that fmu_state.c serializes and
 * validates a deserialized state with are both made from it, so a field cannot be added to
 * the struct without saying what a live instance can hold in it.
 *
 * A list is a macro of one argument FIELD, which it calls once per field as
 * FIELD(kind, name, dimensions):
 *
 *     #define SOME_LAW_STATE(FIELD)        \
 *         FIELD(FINITE_REAL, xi, )         \
 *         FIELD(REAL, rates, [2])          \
 *         FIELD(FLAG, engaged, )
 *     typedef struct { SOME_LAW_STATE(STATE_MEMBER) } SomeLawState;
 *
 * kind: FINITE_REAL, a double that a live instance only ever holds finite (a NaN or an
 * infinity there is refused); REAL, any double; FLAG, a bool. dimensions: empty for a scalar,
 * [n] for an array. Every member of ModelInternal comes from such a list; the model file lists
 * them all in MODEL_INTERNAL_FIELDS, with STATE_FIELD for a member of ModelInternal itself and
 * STATE_FIELD_IN for a member of one of its parts. */
#ifndef AUV_INTERNAL_STATE_H
#define AUV_INTERNAL_STATE_H

#include <stdbool.h>
#include <stddef.h>

typedef enum { FIELD_FINITE_REAL, FIELD_REAL, FIELD_FLAG } FieldKind;

typedef struct {
    const char *name; /* as the serialized state and the messages name it, e.g. "guidance.phi" */
    FieldKind kind;
    size_t offset; /* in ModelInternal */
    size_t size;   /* in bytes: an array of size / sizeof(element) elements */
} StateField;

#define STATE_TYPE_FINITE_REAL double
#define STATE_TYPE_REAL double
#define STATE_TYPE_FLAG bool
#define STATE_MEMBER(kind, name, dimensions) STATE_TYPE_##kind name dimensions;
#define STATE_FIELD(kind, name, dimensions)                                                        \
    {#name, FIELD_##kind, offsetof(ModelInternal, name), sizeof(((ModelInternal *)0)->name)},
#define STATE_FIELD_IN(part, kind, name, dimensions)                                               \
    {#part "." #name, FIELD_##kind, offsetof(ModelInternal, part.name),                            \
     sizeof(((ModelInternal *)0)->part.name)},

/* Every field of ModelInternal, defined by the model file. */
extern const StateField MODEL_INTERNAL_FIELDS[];
extern const size_t MODEL_INTERNAL_FIELD_COUNT;

#endif
