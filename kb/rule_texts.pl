:- module(kb_rule_texts,
          [ init_kb/0,
            add_rules/4,            % +Text, +Origin, +Version, -Result:dict
            remove_rules/3,         % +Origin, +Version, -Result:dict
            error_info/3,           % +Error, -Text:string, -Rule
            rules/1,                % -Rules:list(dict)
            rules/2,                % +Origin, -Rules:list(dict)
            rule_costs/2,           % +Run, -Costs:list(dict)
            vocabulary/1,           % -Words:list(dict)
            sensor_strata/1         % -Strata:list(list)
          ]).
:- use_module(library(lists), [member/2, append/3, reverse/2]).
:- use_module(library(apply), [maplist/3, foldl/4]).
:- use_module(library(yall), [(>>)/4, (>>)/5]).
:- use_module(library(pairs), [pairs_values/2, group_pairs_by_key/2]).
:- use_module(library(filesex), [directory_file_path/3]).
:- use_module(rulebase, [load_rules_file/2, error_text/2, error_rule/2, add_rules_text/5,
                         rule_record/5, rule_text/2, remove_origin/3, rule_public_id/2,
                         rule_label/3]).
:- use_module(vocabulary, [vocabulary/4, rule_spent/3]).
:- use_module(sensing, [strata_in_force/1]).

:- dynamic kb_loaded/0.

/** <module> The rule texts as the service sees them

The built-in knowledge loaded once (init_kb/0), the texts users add and
remove as transactions (kb_rulebase does the work: here are the dicts the
service reads), every clause listed with its text, what the texts users
added cost a run, what an error says and which rule it names; and what a
text may be written with: the rule vocabulary and the sensor rules'
strata.
*/

%!  init_kb is det.
%
%   Loads the default knowledge base (once).
init_kb :-
    with_mutex(reprise_init,
               (   kb_loaded
               ->  true
               ;   module_property(kb_rule_texts, file(Here)),
                   file_directory_name(Here, Dir),
                   directory_file_path(Dir, 'default_rules.pl', File),
                   load_rules_file(File, builtin),
                   assertz(kb_loaded)
               )).

%!  add_rules(+Text, +Origin, +Version, -Result:dict) is det.
%
%   Adds the clauses of Text, all or none, as rule set Version (see
%   kb_rulebase). Result has `ids`, `error` (`none` or a message naming
%   what is wrong and where) and `error_kind` (`none`, `syntax`,
%   `unsafe`, `clash` or `invalid`).
add_rules(Text, Origin, Version, _{ids: Ids, error: Message, error_kind: Kind}) :-
    add_rules_text(Text, Origin, Version, Ids, Error),
    (   Error = error(Kind, Message) -> true ; Kind = none, Message = none ).

%!  remove_rules(+Origin, +Version, -Result:dict) is det.
%
%   Removes the clauses added from Origin, all or none, as rule set
%   Version. Result has `removed` (true, or false when there were none)
%   and `error` and `error_kind` as add_rules/4 (`clash` when rules that
%   stay need them).
remove_rules(Origin, Version, _{removed: Removed, error: Message, error_kind: Kind}) :-
    remove_origin(Origin, Version, Error),
    (   Error == none -> Removed = @(true), Kind = none, Message = none
    ;   Error == not_found -> Removed = @(false), Kind = none, Message = none
    ;   Error = error(Kind, Message), Removed = @(false)
    ).

%!  error_info(+Error, -Text:string, -Rule) is det.
%
%   Text says what Error is; Rule is `none`, or the rule a limit cut off
%   (`id`, `kind`, `name`, `limit`).
error_info(E, Text, Rule) :-
    (   catch(error_text(E, Text0), _, fail) -> Text = Text0
    ;   Text = "the knowledge base failed, with an error it cannot describe"
    ),
    (   catch(error_rule(E, Rule0), _, fail) -> Rule = Rule0 ; Rule = none ).

%!  rules(-Rules:list(dict)) is det.
%
%   Every clause of the knowledge base: `id`, `kind`, `name`, `origin`,
%   `time` (when it was added, seconds since the epoch), `text` (as
%   written).
rules(Rules) :-
    findall(_{id: Id, kind: K, name: N, origin: O, time: T, text: Text},
            ( rule_record(Id, K, N, O, T), ( rule_text(Id, Text) -> true ; Text = "" ) ),
            Rules).

%!  rules(+Origin, -Rules:list(dict)) is det.
%
%   As rules/1, the clauses of Origin only (`builtin`, or an added text's id).
rules(Origin0, Rules) :-
    atom_string(Origin, Origin0),
    findall(_{id: Id, kind: K, name: N, origin: Origin, time: T, text: Text},
            ( rule_record(Id, K, N, Origin, T), ( rule_text(Id, Text) -> true ; Text = "" ) ),
            Rules).

%!  rule_costs(+Run, -Costs:list(dict)) is det.
%
%   What each text users added has cost Run since it started
%   (start_run/5), most first: `id` (as users know it), `inferences` (of
%   all its clauses: those spent while one was the innermost added rule
%   running; kb_vocabulary meters them), the `kind`, `name` and `label`
%   (`sensor_rule s1`, `knowing_that slow/0`) of its costliest clause, and
%   `clauses`: its five costliest, each with its `inferences`.
rule_costs(Run, Costs) :-
    findall(Public-(N-_{kind: K, name: Name, label: Label, inferences: N}),
            ( rule_spent(Run, Id, N), N > 0, rule_record(Id, K, Name, _, _),
              rule_public_id(Id, Public), rule_label(K, Name, Label) ),
            Pairs),
    msort(Pairs, Sorted),
    group_pairs_by_key(Sorted, ByText),
    findall(Sum-Text,
            ( member(Public-Clauses0, ByText),
              keysort(Clauses0, Ascending), reverse(Ascending, Clauses1),
              foldl([N-_, S0, S]>>(S is S0 + N), Clauses1, 0, Sum),
              Clauses1 = [_-Top|_],
              pairs_values(Clauses1, All),
              ( length(Shown, 5), append(Shown, _, All) -> true ; Shown = All ),
              Text = _{id: Public, kind: Top.kind, name: Top.name, label: Top.label,
                       inferences: Sum, clauses: Shown} ),
            Texts),
    keysort(Texts, Up),
    reverse(Up, Down),
    pairs_values(Down, Costs).

%!  vocabulary(-Words:list(dict)) is det.
%
%   The rule vocabulary: `name`, `arity`, `category`, `summary`.
vocabulary(Words) :-
    findall(_{name: N, arity: A, category: C, summary: S}, vocabulary(N, A, C, S), Words).

%!  sensor_strata(-Strata:list(list)) is det.
%
%   The names of the sensor rules, stratum by stratum, in the order they
%   are applied.
sensor_strata(Strata) :-
    strata_in_force(S0),
    maplist([stratum(_, Names), Names]>>true, S0, Strata).
