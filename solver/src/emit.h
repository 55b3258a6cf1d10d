/* emit.h: the one writer of every string the solver prints or stores (JSON, YAML scalars). */

#ifndef LBDEM_EMIT_H
#define LBDEM_EMIT_H

#include <stdio.h>
#include <petscsys.h>

/* Events, the -check report and the case kept in a result all go through it: JSON after RFC 8259 and YAML double-quoted scalars. A string may hold
   any bytes: quotes, backslashes and control characters are escaped, and bytes that are not
   UTF-8 become U+FFFD, so that the text is valid whatever a case's name or file name holds.
   Numbers that are not finite are JSON null. The JSON members after an object's first are
   written ", \"key\": value". */
void EmitJSONString(FILE *, const char *s);
void EmitJSONKeyString(FILE *, const char *key, const char *s);
void EmitJSONRealValue(FILE *, double v);
void EmitJSONReal(FILE *, const char *key, double v);
void EmitJSONInt(FILE *, const char *key, PetscInt64 v);
void EmitJSONRealList(FILE *, const PetscReal *v, PetscInt n);
void EmitJSONReals(FILE *, const char *key, const PetscReal *v, PetscInt n);
void EmitJSONInts(FILE *, const char *key, const PetscInt *v, PetscInt n);

/* s as a YAML double-quoted scalar, quotes included. */
void EmitYAMLString(FILE *, const char *s);

/* A dotted key in YAML block style, two spaces a level: the lines that open its parents where
   they differ from those of the key written before it (previous; NULL for the first), then
   "leaf: ". Keys of one parent must follow one another. */
void EmitYAMLKey(FILE *, const char *previous, const char *key);

#endif
