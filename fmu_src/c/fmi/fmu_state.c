/* FMU state: the in-memory copy that fmi2GetFMUstate hands out and fmi2SetFMUstate takes back,
 * and its serialized form, which is checked field by field before anything of it is taken
 * (slave.py's TableSlave does the same for the Python FMUs' states).
 *
 * The serialized form, little-endian on every platform:
 *
 *   header   "AUVSTATE", u32 format (STATE_FORMAT), u32 payload bytes (all that follows the
 *            header), the model identifier and the instantiation token, 64 bytes each, NUL
 *            padded
 *   payload  one record per field: u8 name length, the name, u8 type ('d' float64, 'i' int32,
 *            'b' flags of one byte, 0 or 1, 't' text bytes, NUL-terminated), u32 element count,
 *            the elements
 *
 * The records, in this order: time, mode, outputs_stale, refused, refusal (MESSAGE_SIZE bytes),
 * every FMI variable in value-reference order under its name, every field of
 * MODEL_INTERNAL_FIELDS under its name. A state is taken only if each record is the one this
 * build expects (name, type, count) and holds what a live instance of this FMU can hold: a
 * finite time, a mode that exists, flags 0 or 1, a terminated text (none unless refused),
 * parameters and inputs their setter would take (the variable table: finite Reals, the
 * ranges), internal fields as internal_state.h declares them. A refused state is a refusal
 * like a refused value: Error, the message naming the field, and the next doStep discards. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

#define STATE_MAGIC "AUVSTATE"
#define STATE_FORMAT 1u
#define IDENTITY_SIZE 64 /* bytes for the model identifier, and again for the token */
#define HEADER_SIZE (8 + 4 + 4 + 2 * IDENTITY_SIZE)

/* The in-memory state: which FMU made it (identifier and token, as in the serialized
 * header), then the snapshot. */
typedef struct {
    char identity[2 * IDENTITY_SIZE];
    ModelSnapshot snapshot;
} StoredState;

static void this_identity(char identity[2 * IDENTITY_SIZE])
{
    memset(identity, 0, 2 * IDENTITY_SIZE);
    snprintf(identity, IDENTITY_SIZE, "%s", MODEL_IDENTIFIER);
    snprintf(identity + IDENTITY_SIZE, IDENTITY_SIZE, "%s", MODEL_INSTANTIATION_TOKEN);
}

/* ``text`` of at most ``size`` bytes as a printable, terminated string (for messages). */
static void printable(const char *text, size_t size, char *out, size_t out_size)
{
    size_t i;
    for (i = 0; i < size && i + 1 < out_size && text[i] != '\0'; i++) {
        out[i] = (text[i] >= 0x20 && text[i] < 0x7f) ? text[i] : '?';
    }
    out[i] = '\0';
}

/* ``field`` (IDENTITY_SIZE bytes) holds the text ``text``, NUL-terminated (what follows the
 * NUL is padding). */
static bool holds(const char *field, const char *text)
{
    const size_t length = strlen(text);
    return length < IDENTITY_SIZE && memcmp(field, text, length) == 0 && field[length] == '\0';
}

/* Why the identity ``found`` is not this FMU's, or false. */
static bool identity_problem(const char found[2 * IDENTITY_SIZE], char *why, size_t why_size)
{
    char other[IDENTITY_SIZE], other_token[IDENTITY_SIZE];
    if (holds(found, MODEL_IDENTIFIER) && holds(found + IDENTITY_SIZE, MODEL_INSTANTIATION_TOKEN)) return false;
    printable(found, IDENTITY_SIZE, other, sizeof other);
    printable(found + IDENTITY_SIZE, IDENTITY_SIZE, other_token, sizeof other_token);
    if (!holds(found, MODEL_IDENTIFIER)) {
        snprintf(why, why_size, "it is not a state of %s: it is a state of '%s'", MODEL_IDENTIFIER, other);
    } else {
        snprintf(why, why_size, "it is a state of %s built from other sources (instantiation token %s, "
                 "this FMU's is %s)", MODEL_IDENTIFIER, other_token, MODEL_INSTANTIATION_TOKEN);
    }
    return true;
}

/* ------------------------------------------------------------------ writing */

typedef struct {
    unsigned char *at; /* NULL: only count the bytes */
    size_t used;
} Writer;

static void put_bytes(Writer *writer, const void *data, size_t count)
{
    if (writer->at != NULL) memcpy(writer->at + writer->used, data, count);
    writer->used += count;
}

static void put_unsigned(Writer *writer, uint64_t value, int bytes)
{
    unsigned char little_endian[8];
    int i;
    for (i = 0; i < bytes; i++) little_endian[i] = (unsigned char)(value >> (8 * i));
    put_bytes(writer, little_endian, (size_t)bytes);
}

static void put_record_head(Writer *writer, const char *name, char type, size_t count)
{
    const size_t length = strlen(name);
    put_unsigned(writer, length, 1);
    put_bytes(writer, name, length);
    put_unsigned(writer, (unsigned char)type, 1);
    put_unsigned(writer, count, 4);
}

static void put_reals(Writer *writer, const char *name, const double *values, size_t count)
{
    size_t i;
    put_record_head(writer, name, 'd', count);
    for (i = 0; i < count; i++) {
        uint64_t bits;
        memcpy(&bits, &values[i], sizeof bits);
        put_unsigned(writer, bits, 8);
    }
}

static void put_integer(Writer *writer, const char *name, int32_t value)
{
    put_record_head(writer, name, 'i', 1);
    put_unsigned(writer, (uint32_t)value, 4);
}

static void put_flags(Writer *writer, const char *name, const bool *flags, size_t count)
{
    size_t i;
    put_record_head(writer, name, 'b', count);
    for (i = 0; i < count; i++) put_unsigned(writer, flags[i] ? 1u : 0u, 1);
}

/* ``text`` in ``size`` bytes: its characters, then NUL up to the end. */
static void put_text(Writer *writer, const char *name, const char *text, size_t size)
{
    size_t length = 0, i;
    while (length < size - 1 && text[length] != '\0') length++;
    put_record_head(writer, name, 't', size);
    put_bytes(writer, text, length);
    for (i = length; i < size; i++) put_unsigned(writer, 0, 1);
}

static void put_snapshot(Writer *writer, const ModelSnapshot *snapshot)
{
    size_t i;
    put_reals(writer, "time", &snapshot->time, 1);
    put_integer(writer, "mode", (int32_t)snapshot->mode);
    put_flags(writer, "outputs_stale", &snapshot->outputs_stale, 1);
    put_flags(writer, "refused", &snapshot->refused, 1);
    put_text(writer, "refusal", snapshot->refusal, sizeof snapshot->refusal);
    for (i = 0; i < MODEL_VARIABLE_COUNT; i++) {
        const VariableInfo *variable = &MODEL_VARIABLES[i];
        const char *value = (const char *)&snapshot->values + variable->offset;
        switch (variable->type) {
        case TYPE_REAL: put_reals(writer, variable->name, (const double *)(const void *)value, 1); break;
        case TYPE_INTEGER: put_integer(writer, variable->name, *(const int32_t *)(const void *)value); break;
        case TYPE_BOOLEAN: put_flags(writer, variable->name, (const bool *)(const void *)value, 1); break;
        }
    }
    for (i = 0; i < MODEL_INTERNAL_FIELD_COUNT; i++) {
        const StateField *field = &MODEL_INTERNAL_FIELDS[i];
        const char *value = (const char *)&snapshot->internal + field->offset;
        if (field->kind == FIELD_FLAG) {
            put_flags(writer, field->name, (const bool *)(const void *)value, field->size / sizeof(bool));
        } else {
            put_reals(writer, field->name, (const double *)(const void *)value, field->size / sizeof(double));
        }
    }
}

static void put_state(Writer *writer, const ModelSnapshot *snapshot)
{
    static const ModelSnapshot EMPTY;
    char identity[2 * IDENTITY_SIZE];
    Writer counter = {NULL, 0};
    put_snapshot(&counter, &EMPTY); /* the payload's size: the same for every state */
    this_identity(identity);
    put_bytes(writer, STATE_MAGIC, 8);
    put_unsigned(writer, STATE_FORMAT, 4);
    put_unsigned(writer, counter.used, 4);
    put_bytes(writer, identity, sizeof identity);
    put_snapshot(writer, snapshot);
}

/* ------------------------------------------------------------------ reading */

typedef struct {
    const unsigned char *at;
    size_t left;
    unsigned record; /* the number of the record being read, for messages */
} Reader;

static uint64_t unsigned_at(const unsigned char *bytes, int count)
{
    uint64_t value = 0;
    int i;
    for (i = count - 1; i >= 0; i--) value = (value << 8) | bytes[i];
    return value;
}

static size_t element_size(char type)
{
    return type == 'd' ? 8 : type == 'i' ? 4 : 1;
}

/* Take the next record if it is ``name`` of ``type`` with ``count`` elements that all lie in
 * the data; ``elements`` is then where they start. Else false, and why. */
static bool take_record(Reader *reader, const char *name, char type, size_t count, const unsigned char **elements,
                        char *why, size_t why_size)
{
    size_t length, head, found_count;
    char found_name[256], found_type;
    reader->record++;
    if (reader->left < 1 || reader->left < 1 + (size_t)reader->at[0] + 1 + 4) {
        snprintf(why, why_size, "the data ends before record %u ('%s') is complete", reader->record, name);
        return false;
    }
    length = reader->at[0];
    head = 1 + length + 1 + 4;
    printable((const char *)reader->at + 1, length, found_name, sizeof found_name);
    found_type = (char)reader->at[1 + length];
    found_count = (size_t)unsigned_at(reader->at + 1 + length + 1, 4);
    if (length != strlen(name) || memcmp(reader->at + 1, name, length) != 0 || found_type != type
        || found_count != count) {
        snprintf(why, why_size, "record %u is '%s' (type %c, %lu elements) where '%s' (type %c, %lu "
                 "elements) is expected", reader->record, found_name,
                 found_type >= 0x20 && found_type < 0x7f ? found_type : '?', (unsigned long)found_count, name,
                 type, (unsigned long)count);
        return false;
    }
    if ((reader->left - head) / element_size(type) < count) {
        snprintf(why, why_size, "the data ends inside record %u ('%s')", reader->record, name);
        return false;
    }
    *elements = reader->at + head;
    reader->at += head + count * element_size(type);
    reader->left -= head + count * element_size(type);
    return true;
}

static bool take_reals(Reader *reader, const char *name, double *values, size_t count, char *why, size_t why_size)
{
    const unsigned char *elements;
    size_t i;
    if (!take_record(reader, name, 'd', count, &elements, why, why_size)) return false;
    for (i = 0; i < count; i++) {
        const uint64_t bits = unsigned_at(elements + 8 * i, 8);
        memcpy(&values[i], &bits, sizeof bits);
    }
    return true;
}

static bool take_integer(Reader *reader, const char *name, int32_t *value, char *why, size_t why_size)
{
    const unsigned char *elements;
    uint32_t bits;
    if (!take_record(reader, name, 'i', 1, &elements, why, why_size)) return false;
    bits = (uint32_t)unsigned_at(elements, 4);
    memcpy(value, &bits, sizeof bits);
    return true;
}

/* ``label`` names the field in messages: "flag 'refused'", "internal 'guidance.has_phi_0'". */
static bool take_flags(Reader *reader, const char *name, const char *label, bool *flags, size_t count, char *why,
                       size_t why_size)
{
    const unsigned char *elements;
    size_t i;
    if (!take_record(reader, name, 'b', count, &elements, why, why_size)) return false;
    for (i = 0; i < count; i++) {
        if (elements[i] > 1) {
            snprintf(why, why_size, "%s = %u: it must be 0 or 1", label, (unsigned)elements[i]);
            return false;
        }
        flags[i] = elements[i] == 1;
    }
    return true;
}

static bool take_text(Reader *reader, const char *name, char *text, size_t size, char *why, size_t why_size)
{
    const unsigned char *elements;
    size_t length = 0;
    if (!take_record(reader, name, 't', size, &elements, why, why_size)) return false;
    while (length < size && elements[length] != '\0') length++;
    if (length == size) {
        snprintf(why, why_size, "'%s' is not a text: no NUL in its %lu bytes", name, (unsigned long)size);
        return false;
    }
    memset(text, 0, size);
    memcpy(text, elements, length);
    return true;
}

/* The FMI variables' values: parameters and inputs as their setter would take them. */
static bool take_values(Reader *reader, ModelValues *values, char *why, size_t why_size)
{
    char label[160], problem[128], value_text[48];
    size_t i;
    for (i = 0; i < MODEL_VARIABLE_COUNT; i++) {
        const VariableInfo *variable = &MODEL_VARIABLES[i];
        void *value = (char *)values + variable->offset;
        double number = 0.0;
        bool taken = true;
        snprintf(label, sizeof label, "%s '%s'", CAUSALITY_NAMES[variable->causality], variable->name);
        switch (variable->type) {
        case TYPE_REAL:
            taken = take_reals(reader, variable->name, (double *)value, 1, why, why_size);
            number = *(double *)value;
            break;
        case TYPE_INTEGER:
            taken = take_integer(reader, variable->name, (int32_t *)value, why, why_size);
            number = (double)*(int32_t *)value;
            break;
        case TYPE_BOOLEAN:
            taken = take_flags(reader, variable->name, label, (bool *)value, 1, why, why_size);
            number = *(bool *)value ? 1.0 : 0.0;
            break;
        }
        if (!taken) return false;
        /* outputs and calculated parameters are recomputed, and NaN after a refusal */
        if ((variable->causality == CAUSALITY_PARAMETER || variable->causality == CAUSALITY_INPUT)
            && problem_with(variable, number, problem, sizeof problem)) {
            format_value(variable->type, value, value_text, sizeof value_text);
            snprintf(why, why_size, "%s = %s: it %s", label, value_text, problem);
            return false;
        }
    }
    return true;
}

static bool take_internal(Reader *reader, ModelInternal *internal, char *why, size_t why_size)
{
    char label[160], value_text[48];
    size_t i, k;
    for (i = 0; i < MODEL_INTERNAL_FIELD_COUNT; i++) {
        const StateField *field = &MODEL_INTERNAL_FIELDS[i];
        void *value = (char *)internal + field->offset;
        snprintf(label, sizeof label, "internal '%s'", field->name);
        if (field->kind == FIELD_FLAG) {
            if (!take_flags(reader, field->name, label, (bool *)value, field->size / sizeof(bool), why, why_size)) {
                return false;
            }
            continue;
        }
        if (!take_reals(reader, field->name, (double *)value, field->size / sizeof(double), why, why_size)) {
            return false;
        }
        for (k = 0; field->kind == FIELD_FINITE_REAL && k < field->size / sizeof(double); k++) {
            if (!isfinite(((double *)value)[k])) {
                format_repr(((double *)value)[k], value_text, sizeof value_text);
                if (field->size == sizeof(double)) {
                    snprintf(why, why_size, "%s = %s: it must be finite", label, value_text);
                } else {
                    snprintf(why, why_size, "internal '%s[%lu]' = %s: it must be finite", field->name,
                             (unsigned long)k, value_text);
                }
                return false;
            }
        }
    }
    return true;
}

/* The snapshot the serialized ``bytes`` hold, into ``snapshot``; false and why if they are not
 * a state a live instance of this FMU can hold. */
static bool take_state(const unsigned char *bytes, size_t size, ModelSnapshot *snapshot, char *why,
                       size_t why_size)
{
    char identity[2 * IDENTITY_SIZE], value_text[48];
    uint32_t format, payload;
    int32_t mode;
    Reader reader;
    if (bytes == NULL || size < HEADER_SIZE || memcmp(bytes, STATE_MAGIC, 8) != 0) {
        snprintf(why, why_size, "%lu bytes without the header of a state (\"%s\", format %u)",
                 (unsigned long)(bytes == NULL ? 0 : size), STATE_MAGIC, STATE_FORMAT);
        return false;
    }
    format = (uint32_t)unsigned_at(bytes + 8, 4);
    payload = (uint32_t)unsigned_at(bytes + 12, 4);
    if (format != STATE_FORMAT) {
        snprintf(why, why_size, "a state of format %lu; this FMU reads format %u", (unsigned long)format,
                 STATE_FORMAT);
        return false;
    }
    memcpy(identity, bytes + 16, sizeof identity);
    if (identity_problem(identity, why, why_size)) return false;
    if (payload != size - HEADER_SIZE) {
        snprintf(why, why_size, "the header gives %lu bytes after it, the data has %lu", (unsigned long)payload,
                 (unsigned long)(size - HEADER_SIZE));
        return false;
    }
    memset(snapshot, 0, sizeof *snapshot);
    snapshot->values = MODEL_START_VALUES; /* a table field without a variable keeps its value */
    reader.at = bytes + HEADER_SIZE;
    reader.left = payload;
    reader.record = 0;
    if (!take_reals(&reader, "time", &snapshot->time, 1, why, why_size)) return false;
    if (!isfinite(snapshot->time)) {
        format_repr(snapshot->time, value_text, sizeof value_text);
        snprintf(why, why_size, "time = %s: it must be finite", value_text);
        return false;
    }
    if (!take_integer(&reader, "mode", &mode, why, why_size)) return false;
    if (mode < MODE_INSTANTIATED || mode >= MODE_COUNT) {
        snprintf(why, why_size, "mode = %ld: it must be one of 0 (%s), 1 (%s), 2 (%s), 3 (%s), 4 (%s), 5 (%s)",
                 (long)mode, MODE_NAMES[0], MODE_NAMES[1], MODE_NAMES[2], MODE_NAMES[3], MODE_NAMES[4],
                 MODE_NAMES[5]);
        return false;
    }
    snapshot->mode = (Mode)mode;
    if (!take_flags(&reader, "outputs_stale", "flag 'outputs_stale'", &snapshot->outputs_stale, 1, why, why_size)
        || !take_flags(&reader, "refused", "flag 'refused'", &snapshot->refused, 1, why, why_size)
        || !take_text(&reader, "refusal", snapshot->refusal, sizeof snapshot->refusal, why, why_size)) {
        return false;
    }
    if (!snapshot->refused && snapshot->refusal[0] != '\0') {
        snprintf(why, why_size, "a refusal text but flag 'refused' = 0");
        return false;
    }
    if (!take_values(&reader, &snapshot->values, why, why_size)
        || !take_internal(&reader, &snapshot->internal, why, why_size)) {
        return false;
    }
    if (reader.left != 0) {
        snprintf(why, why_size, "%lu bytes after the last record", (unsigned long)reader.left);
        return false;
    }
    return true;
}

/* ------------------------------------------------------------------ the FMI functions */

/* The stored state at ``*state`` may be overwritten: NULL (a new one is made) or this FMU's. */
static bool may_overwrite(ModelInstance *instance, const char *function, void *const *state)
{
    char why[MESSAGE_SIZE];
    if (state == NULL) {
        log_status(instance, STATUS_ERROR, "%s: the state pointer is NULL", function);
        return false;
    }
    if (*state != NULL && identity_problem(((const StoredState *)*state)->identity, why, sizeof why)) {
        log_status(instance, STATUS_ERROR, "%s: the state to overwrite is not this FMU's: %s", function, why);
        return false;
    }
    return true;
}

static Status store(ModelInstance *instance, const char *function, void **state, const ModelSnapshot *snapshot)
{
    StoredState *stored = *state != NULL ? *state : malloc(sizeof *stored);
    if (stored == NULL) {
        log_status(instance, STATUS_ERROR, "%s: out of memory", function);
        return STATUS_ERROR;
    }
    this_identity(stored->identity);
    stored->snapshot = *snapshot;
    *state = stored;
    return STATUS_OK;
}

Status get_fmu_state(ModelInstance *instance, const char *function, void **state)
{
    if (!may_overwrite(instance, function, state)) return STATUS_ERROR;
    return store(instance, function, state, &instance->s);
}

Status set_fmu_state(ModelInstance *instance, const char *function, const void *state)
{
    char why[MESSAGE_SIZE];
    if (state == NULL) {
        refuse(instance, "%s: state refused: it is NULL", function);
        return STATUS_ERROR;
    }
    /* a state this FMU made was checked when it was made: only whose it is needs checking */
    if (identity_problem(((const StoredState *)state)->identity, why, sizeof why)) {
        refuse(instance, "%s: state refused: %s", function, why);
        return STATUS_ERROR;
    }
    instance->s = ((const StoredState *)state)->snapshot;
    return STATUS_OK;
}

void free_fmu_state(void **state)
{
    if (state == NULL) return;
    free(*state);
    *state = NULL;
}

size_t serialized_state_size(void)
{
    static const ModelSnapshot EMPTY;
    Writer counter = {NULL, 0};
    put_state(&counter, &EMPTY);
    return counter.used;
}

Status serialize_fmu_state(ModelInstance *instance, const char *function, const void *state,
                           unsigned char *bytes, size_t size)
{
    char why[MESSAGE_SIZE];
    Writer writer;
    if (state == NULL || bytes == NULL || size < serialized_state_size()) {
        log_status(instance, STATUS_ERROR, "%s: needs a state and %lu bytes, got %lu", function,
                   (unsigned long)serialized_state_size(), (unsigned long)size);
        return STATUS_ERROR;
    }
    if (identity_problem(((const StoredState *)state)->identity, why, sizeof why)) {
        log_status(instance, STATUS_ERROR, "%s: the state is not this FMU's: %s", function, why);
        return STATUS_ERROR;
    }
    writer.at = bytes;
    writer.used = 0;
    put_state(&writer, &((const StoredState *)state)->snapshot);
    return STATUS_OK;
}

Status deserialize_fmu_state(ModelInstance *instance, const char *function, const unsigned char *bytes,
                             size_t size, void **state)
{
    char why[MESSAGE_SIZE];
    ModelSnapshot snapshot;
    if (!may_overwrite(instance, function, state)) return STATUS_ERROR;
    if (!take_state(bytes, size, &snapshot, why, sizeof why)) {
        refuse(instance, "%s: state refused: %s", function, why);
        return STATUS_ERROR;
    }
    return store(instance, function, state, &snapshot);
}
