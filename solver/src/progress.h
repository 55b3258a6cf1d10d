/* progress.h: a run's progress in the unit it stops on, and the time left (DESIGN.md 6). */

#pragma once
/* Of the stop rules a case gives (run.steps, run.time, run.length_over_width; the first reached
   ends the run), the one nearest its end, what it has reached of what it asks, and the seconds
   left at the recent pace. */

#include "case/case.h"

typedef enum {
  PROGRESS_STEPS,
  PROGRESS_TIME,
  PROGRESS_LENGTH
} ProgressRule;

typedef struct {
  ProgressRule rule;
  double       reached, asked; // steps, s, or L/W
  double       fraction;       // reached / asked, at most 1
} ProgressMeasure;

#define PROGRESS_SAMPLES      64
#define PROGRESS_PACE_SECONDS 30.0 // the pace is measured over about this much of the recent run

typedef struct {
  double wall[PROGRESS_SAMPLES], fraction[PROGRESS_SAMPLES]; // a ring of (wall, fraction)
  int    count, next;
} ProgressPace;

/* The measure of the rule nearest its end after `step` steps at L/W = length_over_width. */
ProgressMeasure ProgressMeasureAt(const Case *c, PetscInt step, double length_over_width);
const char     *ProgressRuleName(ProgressRule rule);
void            ProgressPaceAdd(ProgressPace *pace, double wall, double fraction);
/* Seconds to a fraction of 1 at the pace since the newest sample at least
   PROGRESS_PACE_SECONDS old (else the oldest); NAN before the fraction has moved. */
double ProgressSecondsLeft(const ProgressPace *pace);
