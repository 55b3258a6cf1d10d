#include <stdio.h>
#include "xdmf.h"

/* A hyperslab of snapshot s of a growing dataset of shape (S, dims...). */
static void Slab(FILE *fp, const char *h5, const char *dataset, PetscInt s, PetscInt S, int rank, const long long dims[], const char *type)
{
  fprintf(fp, "        <DataItem ItemType=\"HyperSlab\" Dimensions=\"");
  for (int k = 0; k < rank; k++) fprintf(fp, "%s%lld", k ? " " : "", dims[k]);
  fprintf(fp, "\" Type=\"HyperSlab\">\n          <DataItem Dimensions=\"3 %d\" Format=\"XML\">%" PetscInt_FMT, rank + 1, s);
  for (int k = 0; k < rank; k++) fprintf(fp, " 0");
  for (int k = 0; k <= rank; k++) fprintf(fp, " 1");
  fprintf(fp, " 1");
  for (int k = 0; k < rank; k++) fprintf(fp, " %lld", dims[k]);
  fprintf(fp, "</DataItem>\n          <DataItem Dimensions=\"%" PetscInt_FMT, S);
  for (int k = 0; k < rank; k++) fprintf(fp, " %lld", dims[k]);
  fprintf(fp, "\" %s Format=\"HDF\">%s:%s</DataItem>\n        </DataItem>\n", type, h5, dataset);
}

static const char *DOUBLE = "NumberType=\"Float\" Precision=\"8\"", *INT = "NumberType=\"Int\" Precision=\"8\"";

static void FluidGrid(FILE *fp, const XdmfLayout *l, PetscInt s)
{
  const long long vec[4] = {l->nz, l->ny, l->nx, 3}, sca[3] = {l->nz, l->ny, l->nx};

  fprintf(fp, "     <Grid Name=\"fluid\" GridType=\"Uniform\">\n      <Time Value=\"%.17g\"/>\n", (double)l->time[s]);
  fprintf(fp, "      <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"%" PetscInt_FMT " %" PetscInt_FMT " %" PetscInt_FMT "\"/>\n", l->nz, l->ny, l->nx);
  fprintf(fp, "      <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n        <DataItem Dimensions=\"3\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n", 0.5 * (double)l->dx, (double)l->y0, 0.5 * (double)l->dx); // z, y, x
  fprintf(fp, "        <DataItem Dimensions=\"3\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n      </Geometry>\n", (double)l->dx, (double)l->dx, (double)l->dx);
  fprintf(fp, "      <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, l->h5, "/snapshots/fields/velocity", s, l->count, 4, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n      <Attribute Name=\"density\" AttributeType=\"Scalar\" Center=\"Node\">\n");
  Slab(fp, l->h5, "/snapshots/fields/density", s, l->count, 3, sca, DOUBLE);
  fprintf(fp, "      </Attribute>\n     </Grid>\n");
}

static void ParticleGrid(FILE *fp, const XdmfLayout *l, PetscInt s)
{
  const long long vec[2] = {l->particles, 3};

  fprintf(fp, "     <Grid Name=\"particles\" GridType=\"Uniform\">\n      <Time Value=\"%.17g\"/>\n", (double)l->time[s]);
  fprintf(fp, "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"%" PetscInt_FMT "\"/>\n      <Geometry GeometryType=\"XYZ\">\n", l->particles);
  Slab(fp, l->h5, "/snapshots/particles/position", s, l->count, 2, vec, DOUBLE);
  fprintf(fp, "      </Geometry>\n      <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, l->h5, "/snapshots/particles/velocity", s, l->count, 2, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n      <Attribute Name=\"angular_velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, l->h5, "/snapshots/particles/angular_velocity", s, l->count, 2, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n");
  for (int k = 0; k < 3; k++) {
    const char *name = k == 0 ? "radius" : k == 1 ? "species" : "id";
    fprintf(fp, "      <Attribute Name=\"%s\" AttributeType=\"Scalar\" Center=\"Node\">\n        <DataItem Dimensions=\"%" PetscInt_FMT "\" %s Format=\"HDF\">%s:/snapshots/particles/%s</DataItem>\n      </Attribute>\n", name, l->particles, k ? INT : DOUBLE, l->h5, name);
  }
  fprintf(fp, "     </Grid>\n");
}

PetscErrorCode XdmfWrite(const char *path, const XdmfLayout *l)
{
  char  tmp[PETSC_MAX_PATH_LEN + 8];
  FILE *fp;

  PetscFunctionBeginUser;
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
  fp = fopen(tmp, "w");
  PetscCheck(fp, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot write %s", tmp);
  fprintf(fp, "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n");
  for (int part = 0; part < 2; part++) {
    if (part == 0 ? !l->nx : !l->particles) continue;
    fprintf(fp, "  <Grid Name=\"%s\" GridType=\"Collection\" CollectionType=\"Temporal\">\n", part == 0 ? "fluid" : "particles");
    for (PetscInt s = 0; s < l->count; s++) {
      if (part == 0) FluidGrid(fp, l, s);
      else ParticleGrid(fp, l, s);
    }
    fprintf(fp, "  </Grid>\n");
  }
  fprintf(fp, " </Domain>\n</Xdmf>\n");
  PetscCheck(!fclose(fp) && !rename(tmp, path), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot write %s", path);
  PetscFunctionReturn(0);
}
