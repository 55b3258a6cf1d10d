#ifndef LBDEM_KEYS_H
#define LBDEM_KEYS_H

#include <stddef.h>
#include "case.h"

/* The case's keys, each declared once (keys.c): its name, type, unit, default, limits, the
   scenes that read it, where it goes in Case and a line of help. The table drives reading
   (read.c), the range refusals, the resolved case (report.c), -keys and cases/README.md's key
   reference (cases/keys.py). */

typedef enum {
  KEY_REAL,
  KEY_INT,
  KEY_BOOL,
  KEY_STRING,
  KEY_CHOICE,
  KEY_REALS // a YAML list, a comma list in the options database
} KeyType;

typedef enum {
  KEY_OPTIONAL, // the default is def (numbers) or def_text (names)
  KEY_REQUIRED, // in the scenes that read it
  KEY_DERIVED,  // def_text says from what; def is the sentinel stored until then
  KEY_ABSENT    // nothing unless given (def_text says what that means)
} KeyDefault;

/* The scenes that read a key; elsewhere a key given is refused as unused. */
typedef enum {
  IN_ANY,
  IN_FLUID,      // a fluid block: a clear fluid or a suspension
  IN_SHEAR_WAVE, // fluid.initial.type = shear_wave
  IN_PARTICLES,  // a dry scene or a suspension
  IN_SUSPENSION, // fluid and particles
  IN_DRY,        // particles without fluid
  IN_PACKING,    // particles without particles.positions
  IN_EXPLICIT,   // particles.positions
  IN_ROUGH       // particles between rough walls
} KeyScene;

#define KEY_MIN      0x1
#define KEY_MIN_OPEN 0x2 // the minimum itself is refused
#define KEY_MAX      0x4
#define KEY_MAX_OPEN 0x8
#define KEY_NOSTORE  0x10 // not kept in the resolved case (a file name that follows -output)

typedef struct CaseKey CaseKey;
struct CaseKey {
  const char        *name; // dotted, as in the YAML; -name_with_underscores in the options database
  KeyType            type;
  const char        *unit; // CF (UDUNITS) spelling, as the result's units attributes; "" for names
  KeyDefault         given;
  double             def;      // numbers and bools; sentinel of KEY_DERIVED and KEY_ABSENT
  const char        *def_text; // choices and strings; what KEY_DERIVED and KEY_ABSENT mean
  unsigned           flags;
  double             min, max;
  const char *const *choices; // KEY_CHOICE: the names; KEY_REAL and KEY_INT: names taken too
  KeyScene           scene;
  ptrdiff_t          offset; // in Case; -1: read by read (or with the row read names)
  size_t             size;   // of the member at offset
  PetscErrorCode (*read)(Case *, const CaseKey *); // a hand reader for a key a flat row does not fit
  const char *help;
};

extern const CaseKey CaseKeys[];
extern const PetscInt CaseKeyCount;

const CaseKey *KeyFind(const char *name);
const char    *KeySceneName(KeyScene);
const char    *KeyTypeName(KeyType);
PetscInt       KeyChoiceCount(const CaseKey *);
PetscBool      KeyInScene(const Case *, KeyScene);

/* The limit's words, "must be positive", "must lie in (0, 1]" (with ", or auto" for names taken too). */
void KeyLimitText(const CaseKey *, char *, size_t);
/* Whether v is within the row's limits (NaN: reported already, so within). */
PetscBool KeyWithin(const CaseKey *, double v);

/* -keys: the table as JSON lines, one key a line. */
void KeysPrintJSON(FILE *);

#endif
