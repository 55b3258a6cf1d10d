#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>
#include "xdmf.h"

/* How a snapshot is appended with the file whole at every moment.

   The file is the head and the grids, the closing tags CLOSE, then, after the root element, a
   processing instruction that holds spaces: the room, OPEN + spaces + TERM. XML allows a
   processing instruction after the root, with any text in it but "?>", and the grids never
   hold "?>" (the result file's name is escaped). A snapshot's grid G is appended in two writes:
     1. G + pad + CLOSE + OPEN into the room, after the old OPEN: the text is inside the
        processing instruction, so the document is the previous one, whatever part is written;
     2. the old CLOSE + OPEN overwritten with white space: now G is in the collection, the new
        CLOSE closes it and the new OPEN opens what is left of the room.
   Write 2 is the commit. It is 42 bytes that never cross a 4096-byte boundary of the file (pad
   sees to it), and a write within one page is done whole or not at all when a kill arrives:
   Linux copies a write into the page cache one page or folio at a time and checks for a fatal
   signal only between them (generic_perform_write, iomap_write_iter); a page is at least 4096
   bytes and folios are aligned to their size. A reader that reads the file while it grows
   (page after page) also gets a whole document, since no commit crosses a page.
   When the room is too small it grows by whole pages, each a new processing instruction
   written within its page, then joined to the room by turning the room's "?" of TERM into a
   space: two more writes, each keeping the document whole. The cost of a snapshot is its
   grid, the commit and about one page of room: O(its size).
   The room stays when the run ends (less than a page or two of spaces): cutting it off would
   leave a reader that read part of it before the cut with an unterminated instruction.
   Nothing is synced to disk (as the result file's rows: they survive a killed process, not a
   crash of the machine). */

#define PAGE 4096

static const char HEAD[]  = "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n  <Grid Name=\"%s\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
static const char CLOSE[] = "  </Grid>\n </Domain>\n</Xdmf>\n";
static const char OPEN[]  = "<?lbdem-room "; // after the last snapshot: room for the next ones
static const char TERM[]  = "?>\n";

#define NCLOSE ((long long)sizeof(CLOSE) - 1)
#define NOPEN  ((long long)sizeof(OPEN) - 1)
#define NTERM  ((long long)sizeof(TERM) - 1)
_Static_assert(sizeof(CLOSE) + sizeof(OPEN) <= 64, "the commit's spaces (XdmfAppend)");

static const char *DOUBLE = "NumberType=\"Float\" Precision=\"8\"", *INT = "NumberType=\"Int\" Precision=\"8\"";

/* A hyperslab of snapshot s of a growing dataset of shape (S, dims...): S = s + 1, the
   dataset's extent when the grid is written (it only grows). */
static void Slab(FILE *fp, const char *h5, const char *dataset, PetscInt s, int rank, const long long dims[], const char *type)
{
  fprintf(fp, "        <DataItem ItemType=\"HyperSlab\" Dimensions=\"");
  for (int k = 0; k < rank; k++) fprintf(fp, "%s%lld", k ? " " : "", dims[k]);
  fprintf(fp, "\" Type=\"HyperSlab\">\n          <DataItem Dimensions=\"3 %d\" Format=\"XML\">%" PetscInt_FMT, rank + 1, s);
  for (int k = 0; k < rank; k++) fprintf(fp, " 0");
  for (int k = 0; k <= rank; k++) fprintf(fp, " 1");
  fprintf(fp, " 1");
  for (int k = 0; k < rank; k++) fprintf(fp, " %lld", dims[k]);
  fprintf(fp, "</DataItem>\n          <DataItem Dimensions=\"%" PetscInt_FMT, s + 1);
  for (int k = 0; k < rank; k++) fprintf(fp, " %lld", dims[k]);
  fprintf(fp, "\" %s Format=\"HDF\">%s:%s</DataItem>\n        </DataItem>\n", type, h5, dataset);
}

static void FluidGrid(FILE *fp, const Xdmf *x, PetscInt s, PetscReal time)
{
  const XdmfLayout *l      = &x->layout;
  const long long   vec[4] = {l->nz, l->ny, l->nx, 3}, sca[3] = {l->nz, l->ny, l->nx};

  fprintf(fp, "     <Grid Name=\"fluid\" GridType=\"Uniform\">\n      <Time Value=\"%.17g\"/>\n", (double)time);
  fprintf(fp, "      <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"%" PetscInt_FMT " %" PetscInt_FMT " %" PetscInt_FMT "\"/>\n", l->nz, l->ny, l->nx);
  fprintf(fp, "      <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n        <DataItem Dimensions=\"3\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n", 0.5 * (double)l->dx, (double)l->y0, 0.5 * (double)l->dx); // z, y, x
  fprintf(fp, "        <DataItem Dimensions=\"3\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n      </Geometry>\n", (double)l->dx, (double)l->dx, (double)l->dx);
  fprintf(fp, "      <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/fields/velocity", s, 4, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n      <Attribute Name=\"density\" AttributeType=\"Scalar\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/fields/density", s, 3, sca, DOUBLE);
  fprintf(fp, "      </Attribute>\n     </Grid>\n");
}

static void ParticleGrid(FILE *fp, const Xdmf *x, PetscInt s, PetscReal time)
{
  const XdmfLayout *l      = &x->layout;
  const long long   vec[2] = {l->particles, 3};

  fprintf(fp, "     <Grid Name=\"particles\" GridType=\"Uniform\">\n      <Time Value=\"%.17g\"/>\n", (double)time);
  fprintf(fp, "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"%" PetscInt_FMT "\"/>\n      <Geometry GeometryType=\"XYZ\">\n", l->particles);
  Slab(fp, x->h5, "/snapshots/particles/position", s, 2, vec, DOUBLE);
  fprintf(fp, "      </Geometry>\n      <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/particles/velocity", s, 2, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n      <Attribute Name=\"angular_velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/particles/angular_velocity", s, 2, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n");
  for (int k = 0; k < 3; k++) {
    const char *name = k == 0 ? "radius" : k == 1 ? "species" : "id";
    fprintf(fp, "      <Attribute Name=\"%s\" AttributeType=\"Scalar\" Center=\"Node\">\n        <DataItem Dimensions=\"%" PetscInt_FMT "\" %s Format=\"HDF\">%s:/snapshots/particles/%s</DataItem>\n      </Attribute>\n", name, l->particles, k ? INT : DOUBLE, x->h5, name);
  }
  fprintf(fp, "     </Grid>\n");
}

/* Snapshot s as the temporal collection's child: a uniform grid, or with fields and particles
   a spatial collection of both. */
static void Snapshot(FILE *fp, const Xdmf *x, PetscInt s, PetscReal time)
{
  const PetscBool both = (PetscBool)(x->layout.nx && x->layout.particles);

  if (both) fprintf(fp, "   <Grid Name=\"snapshot\" GridType=\"Collection\" CollectionType=\"Spatial\">\n    <Time Value=\"%.17g\"/>\n", (double)time);
  if (x->layout.nx) FluidGrid(fp, x, s, time);
  if (x->layout.particles) ParticleGrid(fp, x, s, time);
  if (both) fprintf(fp, "   </Grid>\n");
}

static PetscErrorCode PWrite(const Xdmf *x, const char *buf, long long n, long long offset)
{
  PetscFunctionBeginUser;
  while (n > 0) {
    const ssize_t w = pwrite(x->fd, buf, (size_t)n, (off_t)offset);
    if (w < 0 && errno == EINTR) continue;
    PetscCheck(w > 0, PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot write %s: %s", x->path, w < 0 ? strerror(errno) : "no space");
    buf += w;
    n -= w;
    offset += w;
  }
  PetscFunctionReturn(0);
}

/* Spaces before CLOSE at `at` so that CLOSE + OPEN, the next commit, lies within one page. */
static long long Pad(long long at)
{
  return at % PAGE + NCLOSE + NOPEN > PAGE ? PAGE - at % PAGE : 0;
}

/* Grow the room to at least `need` bytes, a page at a time (see the top of the file). */
static PetscErrorCode Grow(Xdmf *x, long long need)
{
  char buf[PAGE];

  PetscFunctionBeginUser;
  while (x->end - x->reserve < need) {
    long long eof = x->end + NTERM, room = PAGE - eof % PAGE;
    if (room < NOPEN + NTERM + 1) { // no processing instruction fits before the page's end: white space to it
      memset(buf, '\n', (size_t)room);
      PetscCall(PWrite(x, buf, room, eof));
      eof += room;
      room = PAGE;
    }
    memset(buf, ' ', (size_t)room);
    memcpy(buf, OPEN, (size_t)NOPEN);
    memcpy(buf + room - NTERM, TERM, (size_t)NTERM);
    PetscCall(PWrite(x, buf, room, eof)); // a second processing instruction, in one page
    PetscCall(PWrite(x, " ", 1, x->end)); // the first now runs on to the second's end
    x->end = eof + room - NTERM;
  }
  PetscFunctionReturn(0);
}

PetscErrorCode XdmfSetUp(Xdmf *x, const char *path, const char *h5, const XdmfLayout *l)
{
  size_t n = 0;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(x, sizeof(*x)));
  x->layout = *l;
  x->fd     = -1;
  PetscCall(PetscStrncpy(x->path, path, sizeof(x->path)));
  for (const char *c = h5; *c; c++) { // text of the XML: &, < and > escaped (so no "?>" either)
    const char *e = *c == '&' ? "&amp;" : *c == '<' ? "&lt;" : *c == '>' ? "&gt;" : NULL;
    size_t      m = e ? strlen(e) : 1;
    PetscCheck(n + m < sizeof(x->h5), PETSC_COMM_SELF, PETSC_ERR_ARG_SIZ, "result file name too long: %s", h5);
    memcpy(x->h5 + n, e ? e : c, m);
    n += m;
  }
  PetscFunctionReturn(0);
}

/* The text written at `offset` for snapshot s: its grid, padded, CLOSE and OPEN; for the first
   snapshot the head before it and TERM after (the room is empty). *tail is the offset of CLOSE. */
static PetscErrorCode Text(const Xdmf *x, PetscReal time, long long offset, char **text, long long *n, long long *tail)
{
  const char *name = x->layout.nx && x->layout.particles ? "snapshots" : x->layout.nx ? "fluid" : "particles";
  size_t      size = 0;
  FILE       *fp;
  long long   pad;

  PetscFunctionBeginUser;
  fp = open_memstream(text, &size);
  PetscCheck(fp, PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  if (x->fd < 0) fprintf(fp, HEAD, name);
  Snapshot(fp, x, x->count, time);
  PetscCheck(!fflush(fp), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  *tail = offset + (long long)size;
  pad   = Pad(*tail);
  *tail += pad;
  fprintf(fp, "%*s%s%s%s", (int)pad, "", CLOSE, OPEN, x->fd < 0 ? TERM : "");
  PetscCheck(!fclose(fp), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  *n = (long long)size;
  PetscFunctionReturn(0);
}

/* The first snapshot writes the whole file, to a temporary file renamed over any earlier one (a
   restart's, say), so the name always holds a whole document; the descriptor stays open. Each
   later one is appended in place, as the top of the file says. */
PetscErrorCode XdmfAppend(Xdmf *x, PetscReal time)
{
  char     *text = NULL, spaces[64];
  long long n, tail;

  PetscFunctionBeginUser;
  if (x->fd < 0) {
    char tmp[PETSC_MAX_PATH_LEN + 8];
    PetscCall(Text(x, time, 0, &text, &n, &tail));
    PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", x->path));
    x->fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC, 0666);
    PetscCheck(x->fd >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot write %s: %s", tmp, strerror(errno));
    PetscCall(PWrite(x, text, n, 0));
    PetscCheck(!rename(tmp, x->path), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot rename %s to %s: %s", tmp, x->path, strerror(errno));
    x->end = n - NTERM;
  } else {
    PetscCall(Text(x, time, x->reserve, &text, &n, &tail));
    PetscCall(Grow(x, n));
    PetscCall(PWrite(x, text, n, x->reserve)); // 1. inside the room: the document is the previous one
    memset(spaces, ' ', sizeof(spaces));
    spaces[x->reserve - x->tail - 1] = '\n'; // so that the grid starts its line
    PetscCall(PWrite(x, spaces, x->reserve - x->tail, x->tail)); // 2. the commit, within one page
  }
  free(text);
  x->tail    = tail;
  x->reserve = tail + NCLOSE + NOPEN;
  x->count++;
  PetscFunctionReturn(0);
}

PetscErrorCode XdmfClose(Xdmf *x)
{
  PetscFunctionBeginUser;
  if (x->fd < 0) PetscFunctionReturn(0);
  PetscCheck(!close(x->fd), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot write %s: %s", x->path, strerror(errno));
  x->fd = -1;
  PetscFunctionReturn(0);
}
