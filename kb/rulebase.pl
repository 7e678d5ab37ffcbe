:- module(kb_rulebase,
          [ load_rules_file/2,      % +File, +Origin
            add_rules_text/3,       % +Text, +Origin, -Ids
            add_rules_text/5,       % +Text, +Origin, +Version, -Ids, -Error
            remove_origin/3,        % +Origin, +Version, -Error
            remove_rules/1,         % +Id
            rule_record/5,          % ?Id, ?Kind, ?Name, ?Origin, ?Time
            rule_text/2,            % ?Id, ?Text
            rule_kind/2,            % +Clause, -Kind
            rule_set_version/1,     % -Version
            set_rule_set_version/1, % +Version
            rule_public_id/2,       % +Id, -PublicId
            error_text/2,           % +Error, -Text:string
            error_rule/2,           % +Error, -Rule:dict
            recovery_rule_in_order/4,% -Name, -Rule, -VarNames, -Id
            recovery_rule_for/5,    % +Goals, -Name, -Rule, -VarNames, -Id
            rule_count/1,           % -N
            instruction_rule/2,     % +Instruction, -Id
            rule_label/3            % +Kind, +Name, -Label
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(apply), [maplist/2, maplist/3, exclude/3, include/3]).
:- use_module(library(lists), [member/2, append/3, subtract/3, nth1/3]).
:- use_module(library(ordsets), [ord_memberchk/2]).
:- use_module(library(occurs), [sub_term/2]).
:- use_module(library(error), [domain_error/2, permission_error/3]).
:- use_module(library(aggregate), [aggregate_all/3]).
:- use_module(library(yall), [(>>)/2, (>>)/3]).
:- use_module(rules, []).
:- use_module(settings, [kb_setting/2]).
:- use_module(sandbox, [checked_body/2, read_user_term/4]).
:- use_module(models, [shrunk/3, fact_attribute/2, effect_fact/3]).
:- use_module(shapes, [clause_shape/2]).
:- use_module(sensing, [reading/1, set_sensor_rules/1, add_sensor_rules/1,
                        remove_sensor_rules/1, sensor_produces/2]).

:- dynamic rule_record/5,            % Id, Kind, Name, Origin, Time
           rule_clause/2,            % Id, ClauseRef
           rule_key/3,               % Key, Origin, Id: what a text defines
           rule_text/2,              % Id, Text: the clause as written
           version/1,                % the rule set's version
           clauses_held/2,           % builtin or added, how many clauses there are of them
           % The recovery rules indexed (index_recovery_rule/1):
           recovery_rank/2,          % Id, its place in the order recovery tries rules in
           recovery_goal/2.          % Key (goal_key/2), Id: a rule with a goal like that

/** <module> Reading rules into the knowledge base

Every piece of knowledge, the default rules of default_rules.pl and the
rules users add at run time alike, comes in through here: read as Prolog
terms with the operators of kb_ops, checked for its kind and shape, its
body compiled against the rule vocabulary (kb_sandbox:checked_body/2),
and asserted into module kb_rules, where the reasoning finds it. Each
clause gets a record: its id, kind, name, origin and the time it was
added.

A text is added all or none, in one transaction: after its clauses are
in, the knowledge base as a whole must still keep its rules in their
place, or the transaction is undone:

  - names of recovery and sensor rules are unique;
  - what a text defines, only it defines: an instruction's syntax and
    semantics (instruction/2, prec/2, post/2, robot_command/2,
    compound_action/2), a piece of knowledge by name and arity, an
    anticipation, a tolerance, a sensed or watched attribute; and no two
    instructions are written with the same words;
  - a knowing_that head is never a fact a model holds (a sensed fact,
    a sensor rule's conclusion, a postcondition's fact, a reading) nor
    a word of the vocabulary, so knowledge cannot stand in for the
    sensors;
  - every action of a recovery rule (and every step a compound action
    lists) is an instruction, a compound action, or one of compute/1,
    revise/1, resume/1, stop/1;
  - a tolerance names a setting, one per attribute;
  - the sensor rules can be ordered in strata (kb_sensing).

Removing the clauses of a text is one transaction too, checked the same
way. The rule set has a version, set by the caller with every change, so
that a decision can say which rule set it was made with.

    ?- add_rules_text("recovery_rule(wait, to_obtain [x] when [] do []).",
                      user, 1, Ids, Error).
    Ids = [r57], Error = none.

Recovery and sensor rules keep the names their author gave the variables
(recovery_rule/3 and sensor_rule/3 in kb_rules), so that a proof can say
`P = xyz(0.55, -0.04, 0.025)` rather than `_123 = ...`.
*/

%!  rule_kind(+Clause, -Kind) is semidet.
%
%   Kind is the kind of knowledge Clause (a term as read) adds.
rule_kind((Head :- _), Kind) :- !,
    head_kind(Head, Kind).
rule_kind(Head, Kind) :-
    head_kind(Head, Kind).

head_kind(Head, Kind) :-
    callable(Head),
    functor(Head, Name, Arity),
    kind(Name, Arity, Kind, _).

% kind(Name, Arity, Kind, MayHaveBody)
kind(instruction, 2, instruction, false).
kind(prec, 2, precondition, true).
kind(post, 2, postcondition, true).
kind(anticipated, 1, anticipation, true).
kind(sensed_attribute, 1, sensed_attribute, false).
kind(watched_during, 1, watched_during, false).
kind(tolerance, 2, tolerance, false).
kind(robot_command, 2, robot_command, true).
kind(sensor_rule, 2, sensor_rule, false).
kind(recovery_rule, 2, recovery_rule, false).
kind(knowing_that, 1, knowing_that, true).
kind(compound_action, 2, compound_action, true).
kind(wording, 2, wording, false).
kind(fact_form, 1, fact_form, false).

% The kinds that give an instruction its syntax and semantics.
semantics_kind(instruction).
semantics_kind(precondition).
semantics_kind(postcondition).
semantics_kind(robot_command).
semantics_kind(compound_action).

%!  rule_set_version(-Version) is det.
rule_set_version(V) :-
    (   version(V0) -> V = V0 ; V = 0 ).

%!  set_rule_set_version(+Version) is det.
set_rule_set_version(V) :-
    must_be_version(V),
    transaction(( retractall(version(_)), assertz(version(V)) )).

must_be_version(V) :-
    (   integer(V), V >= 0 -> true ; domain_error(rule_set_version, V) ).

%!  load_rules_file(+File, +Origin) is det.
%
%   Adds every clause of File, all or none.
%
%   @error syntax_error or the first violated rule of the module doc.
load_rules_file(File, Origin) :-
    read_file_to_string(File, Text, []),
    text_clauses(Text, Clauses),
    rule_set_version(V),
    add_clauses(Clauses, Origin, V, _).

%!  add_rules_text(+Text, +Origin, -Ids:list) is det.
%
%   As add_rules_text/5, keeping the version, raising the error.
add_rules_text(Text, Origin, Ids) :-
    rule_set_version(V),
    text_clauses(Text, Clauses),
    add_clauses(Clauses, Origin, V, Ids).

%!  add_rules_text(+Text, +Origin, +Version, -Ids:list, -Error) is det.
%
%   Adds the clauses in Text, all or none, and sets the rule set's
%   version to Version. Error is `none` or error(Kind, Message): Kind
%   `syntax`, `unsafe` (a goal outside the vocabulary), `clash` (with
%   rules already there) or `invalid`; Message says what and where (line
%   and column for syntax errors, the goal for an unsafe body).
add_rules_text(Text, Origin, Version, Ids, Error) :-
    % errors only: a limit that cuts the call off goes on to kb_sandbox:limited/1
    catch(( must_be_version(Version),
            text_clauses(Text, Clauses),
            add_clauses(Clauses, Origin, Version, Ids0),
            Result = ok(Ids0) ),
          error(Formal, Context),
          ( E = error(Formal, Context), error_kind(E, Kind), error_text(E, Message),
            Result = error(Kind, Message) )),
    (   Result = ok(Ids1) -> Ids = Ids1, Error = none ; Ids = [], Error = Result ).

text_clauses(Text, Clauses) :-
    setup_call_cleanup(
        open_string(Text, In),
        read_clauses(In, Text, Clauses),
        close(In)),
    (   Clauses == []
    ->  domain_error(rule_text, "no clauses")
    ;   true
    ).

% Each clause with its variable names and its text as written.
read_clauses(In, Text, Clauses) :-
    read_user_term(In, T, VNs, Span),
    (   Span == end
    ->  Clauses = []
    ;   Span = Start-End,
        Length is End - Start,
        sub_string(Text, Start, Length, _, Written),
        Clauses = [clause(T, VNs, Written)|Rest],
        read_clauses(In, Text, Rest)
    ).

% All or none: the clauses, the checks of the whole, the version, in one
% transaction (undone on any error, a limit cutting the call off included).
add_clauses(Clauses, Origin, Version, Ids) :-
    room_for(Clauses, Origin),
    transaction(( maplist(add_clause(Origin), Clauses, Ids),
                  length(Ids, Added),
                  count_clauses(Origin, Added),
                  check_knowledge(Ids),
                  retractall(version(_)),
                  assertz(version(Version)) )).

count_clauses(Origin, N) :-
    (   Origin == builtin -> Kind = builtin ; Kind = added ),
    (   retract(clauses_held(Kind, N0)) -> true ; N0 = 0 ),
    N1 is N0 + N,
    assertz(clauses_held(Kind, N1)).

%!  rule_count(-N:integer) is det.
%
%   How many clauses the knowledge base holds, built-in and added.
rule_count(N) :-
    aggregate_all(sum(K), clauses_held(_, K), N).

% The knowledge base holds at most max_added_clauses clauses added by users.
room_for(Clauses, Origin) :-
    (   Origin == builtin
    ->  true
    ;   kb_setting(max_added_clauses, Max),
        (   clauses_held(added, Have) -> true ; Have = 0 ),
        length(Clauses, New),
        (   Have + New > Max
        ->  format(atom(M), "the knowledge base holds ~D added clauses; ~D more would pass max_added_clauses (~D)",
                   [Have, New, Max]),
            permission_error(add, rule, M)
        ;   true
        )
    ).

%!  remove_origin(+Origin, +Version, -Error) is det.
%
%   Removes every clause added from Origin (a user's text), in one
%   transaction, and sets the version. Error is `none`, `not_found`, or
%   error(clash, Message) when rules that stay need what would go (a
%   compound action a recovery rule uses, say).
remove_origin(Origin, Version, Error) :-
    (   Origin == builtin
    ->  Error = not_found
    ;   \+ rule_record(_, _, _, Origin, _)
    ->  Error = not_found
    ;   catch(( transaction(( findall(Id-Kind, rule_record(Id, Kind, _, Origin, _), Gone),
                              forall(member(Id-_, Gone), remove_rules(Id)),
                              length(Gone, Removed),
                              Fewer is -Removed,
                              count_clauses(Origin, Fewer),
                              check_knowledge(removed(Gone)),
                              retractall(version(_)),
                              assertz(version(Version)) )),
                Error = none ),
              error(Formal, Context),
              ( error_text(error(Formal, Context), Message0),
                format(string(Message), "~w cannot be removed: rules that stay need it: ~w",
                       [Origin, Message0]),
                Error = error(clash, Message) ))
    ).

error_kind(error(syntax_error(_), _), syntax) :- !.
error_kind(error(permission_error(call, vocabulary, _), _), unsafe) :- !.
error_kind(error(permission_error(call, sandboxed, _), _), unsafe) :- !.
error_kind(error(instantiation_error, vocabulary(_)), unsafe) :- !.
error_kind(error(_, Context), unsafe) :-              % library(sandbox) as the second wall
    nonvar(Context), Context = sandbox(_, _), !.
error_kind(error(permission_error(add, rule, _), _), clash) :- !.
error_kind(_, invalid).

check_clause(clause(T, _, _)) :-
    (   rule_kind(T, Kind)
    ->  clause_shape(Kind, T)
    ;   domain_error(rule, T)
    ),
    (   sub_term(S, T), compound(S), compound_name_arity(S, '$v', _)
    ->  domain_error(rule_without_reserved_terms,
                     "'$v'/N stands for a sensor's number inside the monitor (kb/watch.pl): no rule may write it")
    ;   true
    ).

add_clause(Origin, clause(T, VNs, Written), Id) :-
    check_clause(clause(T, VNs, Written)),
    rule_kind(T, Kind),
    new_id(Id),
    stored_clause(T, VNs, Origin, Id, Stored, Name),
    assertz(kb_rules:Stored, Ref),
    get_time(Now),
    assertz(rule_record(Id, Kind, Name, Origin, Now)),
    assertz(rule_clause(Id, Ref)),
    assertz(rule_text(Id, Written)),
    (   Origin == builtin -> true ; assertz(kb_vocabulary:user_rule(Id)) ).

stored_clause(recovery_rule(Name, Rule), VNs, _, _, recovery_rule(Name, Rule, VNs), Name) :- !.
stored_clause(sensor_rule(Name, Rule), VNs, _, _, sensor_rule(Name, Rule, VNs), Name) :- !.
stored_clause((Head :- Body), _, Origin, Id, (Head :- Stored), Name) :- !,
    checked_body(Body, Compiled),
    (   Origin == builtin
    ->  Stored = Compiled
    ;   % (a disjunction, not if-then-else: a cut in the body still cuts the clause)
        Stored = ( kb_vocabulary:enter_user_rule(Id, Outer),
                   (   Compiled, kb_vocabulary:leave_user_rule(Outer)
                   ;   kb_vocabulary:failed_user_rule(Outer)
                   ) )
    ),
    clause_name(Head, Name).
stored_clause(Head, _, _, _, Head, Name) :-
    clause_name(Head, Name).

clause_name(Head, Name) :-
    functor(Head, F, _),
    arg(1, Head, First),
    (   callable(First)
    ->  functor(First, FN, FA),
        format(atom(Name), "~w ~w/~w", [F, FN, FA])
    ;   format(atom(Name), "~w ~q", [F, First])
    ).

% A flag, not a clause: ids are taken outside the transaction that adds a
% text, so two texts added at once never share one.
new_id(Id) :-
    flag(kb_rule_id, N0, N0 + 1),
    N is N0 + 1,
    format(atom(Id), "r~d", [N]).

%!  remove_rules(+Id) is semidet.
%
%   Removes the added clause recorded as Id; fails if there is none (the
%   built-in knowledge cannot be removed). Use remove_origin/3 to remove
%   a text with the checks of the whole.
remove_rules(Id) :-
    rule_record(Id, _, _, Origin, _),
    Origin \== builtin,
    retract(rule_record(Id, _, _, _, _)),
    retractall(rule_key(_, _, Id)),
    retractall(rule_text(Id, _)),
    retractall(kb_vocabulary:user_rule(Id)),
    forall(retract(rule_clause(Id, Ref)), erase(Ref)).

%!  instruction_rule(+Instruction, -Id) is semidet.
%
%   Id is a clause of the text that defines Instruction (its syntax and
%   semantics; one text defines them all).
instruction_rule(I, Id) :-
    callable(I),
    functor(I, F, A),
    rule_key(instruction(F/A), _, Id), !.

%!  rule_public_id(+Id, -PublicId) is det.
%
%   The id users know a clause by: the id of the text it came with (for
%   rules added over HTTP), or its own id for built-in clauses.
rule_public_id(Id, Public) :-
    (   rule_record(Id, _, _, Origin, _), Origin \== builtin
    ->  Public = Origin
    ;   Public = Id
    ).

% ---------------------------------------------------------------------
% Rules keep their place: the checks of the whole knowledge base
% ---------------------------------------------------------------------

% New: the ids just added (all are checked when removing).
% check_knowledge(+Change): Change is the ids just added, or removed(Gone),
% Gone the Id-Kind pairs just removed. What was there stays as it was where
% the change cannot have moved it; else all is checked and ordered again.
check_knowledge(removed(Gone)) :- !,
    (   \+ memberchk(_-knowing_that, Gone),
        findall(Id, member(Id-sensor_rule, Gone), Sensor),
        remove_sensor_rules(Sensor)   % taken out, when no rule that stays reads them
    ->  true
    ;   order_sensor_rules
    ),
    knowledge_is_not_a_model_fact,
    (   ( memberchk(_-instruction, Gone) ; memberchk(_-compound_action, Gone) )
    ->  recovery_actions_known(_)     % an action a rule that stays names may be gone
    ;   true
    ),
    one_tolerance_each,
    forall(member(Id-recovery_rule, Gone), forget_recovery_rule(Id)).
check_knowledge(New) :-
    maplist(unique_name, New),
    maplist(own_knowledge, New),
    (   \+ ( member(Id, New), rule_record(Id, knowing_that, _, _, _) ),
        sensor_rules(New, Added),
        add_sensor_rules(Added)   % added to those in force, when nothing reads them
    ->  true
    ;   order_sensor_rules
    ),
    knowledge_is_not_a_model_fact,
    maplist(recovery_actions_known, New),
    one_tolerance_each,
    maplist(index_recovery_rule, New).

unique_name(Id) :-
    rule_record(Id, Kind, Name, _, _),
    (   memberchk(Kind, [recovery_rule, sensor_rule]),
        rule_record(Other, Kind, Name, OtherOrigin, _), Other \== Id
    ->  where(OtherOrigin, Where),
        format(atom(M), "a ~w named ~w already exists (~w)", [Kind, Name, Where]),
        permission_error(add, rule, M)
    ;   true
    ).

where(builtin, "built in") :- !.
where(Origin, Where) :-
    format(string(Where), "added as ~w", [Origin]).

% What a clause defines, which one text only may define: an instruction's
% syntax and semantics (and a compound action's steps), a piece of
% knowledge by its name and arity, an anticipation, an attribute's
% tolerance, a sensed or watched attribute. Another text adds knowledge of
% other names; it does not add clauses to what this one defined (so a
% text cannot change what the built-in knowledge concludes).
knowledge_key(Kind, Head, instruction(F/A)) :-
    semantics_kind(Kind), !,
    arg(1, Head, I),
    (   callable(I) -> functor(I, F, A) ; domain_error(instruction, I) ).
knowledge_key(knowing_that, knowing_that(K), knowledge(F/A)) :- !,
    functor(K, F, A).
knowledge_key(anticipation, anticipated(C), anticipation(Key)) :- !,
    (   nonvar(C), C = sensed(F), callable(F) -> functor(F, N, A), Key = sensed(N/A)
    ;   callable(C) -> functor(C, N, A), Key = N/A
    ;   domain_error(anticipation, C)
    ).
knowledge_key(tolerance, tolerance(A, _), tolerance(A)) :- !.
knowledge_key(sensed_attribute, sensed_attribute(A), sensed_attribute(A)) :- !.
knowledge_key(watched_during, watched_during(A), watched_during(A)) :- !.
knowledge_key(fact_form, fact_form(F), fact_form(Key)) :- !,
    (   nonvar(F), F = (A = _), atom(A) -> Key = A
    ;   callable(F) -> functor(F, N, Ar), Key = N/Ar
    ;   domain_error(fact_form, F)
    ).
knowledge_key(wording, wording(F, _), wording(Key)) :- !,
    (   nonvar(F), F = (not G) -> Key = not(K0) ; G = F, Key = K0 ),
    (   nonvar(G), G = (A = _), atom(A) -> K0 = A
    ;   callable(G) -> functor(G, N, Ar), K0 = N/Ar
    ;   domain_error(wording, F)
    ).

% The key of each new clause is the text's own.
own_knowledge(Id) :-
    rule_record(Id, Kind, _, Origin, _),
    rule_clause(Id, Ref),
    clause(kb_rules:Head, _, Ref),
    (   knowledge_key(Kind, Head, Key)
    ->  (   rule_key(Key, OtherOrigin, _), OtherOrigin \== Origin
        ->  where(OtherOrigin, Where),
            key_text(Key, What),
            format(atom(M), "~w is defined by another text (~w): a text may add knowledge of its own, not clauses to another's",
                   [What, Where]),
            permission_error(add, rule, M)
        ;   assertz(rule_key(Key, Origin, Id))
        ),
        same_words_check(Kind, Head, Origin)
    ;   true
    ).

key_text(instruction(F/A), T) :- format(atom(T), "instruction ~w/~w", [F, A]).
key_text(knowledge(F/A), T) :- format(atom(T), "knowledge ~w/~w", [F, A]).
key_text(anticipation(K), T) :- format(atom(T), "the anticipation of ~w", [K]).
key_text(tolerance(A), T) :- format(atom(T), "the tolerance of ~w", [A]).
key_text(sensed_attribute(A), T) :- format(atom(T), "sensed attribute ~w", [A]).
key_text(watched_during(A), T) :- format(atom(T), "watched attribute ~w", [A]).
key_text(wording(K), T) :- format(atom(T), "the wording of ~w", [K]).
key_text(fact_form(K), T) :- format(atom(T), "the form of ~w", [K]).

same_words_check(instruction, instruction(I, syntax(Words)), Origin) :- !,
    (   is_list(Words) -> true ; domain_error(instruction_syntax, Words) ),
    (   clause(kb_rules:instruction(J, syntax(Other)), true, Ref),
        rule_clause(OId, Ref), rule_record(OId, _, _, OtherOrigin, _), OtherOrigin \== Origin,
        same_words(Words, Other)
    ->  where(OtherOrigin, Where),
        functor(J, JF, JA), functor(I, IF, IA),
        format(atom(M), "~w/~w would be written with the same words as ~w/~w (~w)",
               [IF, IA, JF, JA, Where]),
        permission_error(add, rule, M)
    ;   true
    ).
same_words_check(_, _, _).

same_words(A, B) :-
    maplist(word_shape, A, SA),
    maplist(word_shape, B, SB),
    SA == SB.

word_shape(W, slot(T)) :- compound(W), !, functor(W, T, _).
word_shape(W, W).

% The facts a model may hold, as Name/Arity: `Attribute = Value` facts,
% sensed and watched attributes, what sensor rules conclude, what
% postconditions add, delete or update, and the raw readings.
% model_fact_functor(+Name/Arity, +PostFacts) is semidet (PostFacts: what
% postconditions add, delete or update, post_facts/1).
model_fact_functor((=)/2, _) :- !.
model_fact_functor(N/Ar, PostFacts) :-
    (   Ar == 0, ( kb_rules:sensed_attribute(N) ; kb_rules:watched_during(N) )
    ;   sensor_produces(N/Ar, _)                 % what sensor rules conclude (indexed)
    ;   ord_memberchk(N/Ar, PostFacts)
    ;   reading(R), functor(R, N, Ar)
    ), !.

post_facts(Facts) :-
    findall(N/Ar, ( clause(kb_rules:post(_, Effects), _), effect_fact(Effects, _, Fact),
                    callable(Fact), functor(Fact, N, Ar) ),
            Fs),
    sort(Fs, Facts).


% (As sets, so that the check takes time in the size of the knowledge base,
% not in its square.)
knowledge_is_not_a_model_fact :-
    findall(N/A, ( clause(kb_rules:knowing_that(K), _), callable(K), functor(K, N, A) ), Ks0),
    sort(Ks0, Knowledge),
    post_facts(PostFacts),
    (   member(N/A, Knowledge), model_fact_functor(N/A, PostFacts)
    ->  once(( clause(kb_rules:knowing_that(K), _, Ref), callable(K), functor(K, N, A) )),
        rule_clause(Id, Ref), rule_record(Id, _, _, Origin, _), where(Origin, Where),
        format(atom(M), "knowing_that(~w) (~w) is about ~w/~w, a fact the models hold: the sensors and the semantics decide it, not knowledge",
               [N, Where, N, A]),
        misplaced(M)
    ;   true
    ).

% The actions of the recovery rules and compound actions of Id, or of all
% of them for a variable Id (a removal may leave an action unknown).
recovery_actions_known(Id) :-
    forall(( rule_of(Id, recovery_rule, Ref),
             clause(kb_rules:recovery_rule(Name, to_obtain _ when _ do Actions, _), true, Ref) ),
           forall(member(A, Actions), known_action(A, recovery_rule(Name)))),
    forall(( rule_of(Id, compound_action, Ref),
             clause(kb_rules:compound_action(C, Steps), _, Ref) ),
           (   is_list(Steps)
           ->  forall(member(S, Steps), known_action(S, compound_action(C)))
           ;   true
           )).

rule_of(Id, Kind, Ref) :-
    rule_record(Id, Kind, _, _, _),
    rule_clause(Id, Ref).

known_action(A, In) :-
    (   var(A)
    ->  in_text(In, IT),
        format(atom(M), "~w has a variable as an action", [IT]),
        misplaced(M)
    ;   recovery_action(A)
    ->  true
    ;   callable(A), functor(A, F, N), functor(T, F, N),
        (   clause(kb_rules:instruction(T, _), true)
        ;   clause(kb_rules:compound_action(T, _), _)
        )
    ->  true
    ;   in_text(In, IT),
        copy_term(A, Shown), numbervars(Shown, 0, _),
        format(atom(M), "~w does ~W, which is neither an instruction, a compound action nor compute/1, revise/1, forget/1, resume/1 or stop/1",
               [IT, Shown, [quoted(true), numbervars(true)]]),
        misplaced(M)
    ).

% A rule that would not keep its place (422; a clash with another is 409).
misplaced(Message) :-
    throw(error(domain_error(rule_in_place, Message), _)).

in_text(recovery_rule(N), T) :- format(atom(T), "recovery rule ~w", [N]).
in_text(compound_action(C), T) :- format(atom(T), "compound action ~q", [C]).

recovery_action(compute(_)).
recovery_action(revise(_)).
recovery_action(forget(_)).
recovery_action(resume(_)).
recovery_action(stop(_)).

one_tolerance_each :-
    (   kb_rules:tolerance(A, S1), kb_rules:tolerance(A, S2), S1 \== S2
    ->  format(atom(M), "attribute ~w has two tolerances, ~w and ~w", [A, S1, S2]),
        permission_error(add, rule, M)
    ;   true
    ).

% The sensor rules among Ids, as kb_sensing takes them.
sensor_rules(Ids, Rules) :-
    findall(sensor(Name, Id, Data, Conclusion),
            ( member(Id, Ids),
              rule_record(Id, sensor_rule, Name, _, _),
              rule_clause(Id, Ref),
              clause(kb_rules:sensor_rule(Name, if Data then Conclusion, _), true, Ref) ),
            Rules).

% The sensor rules, with their ids and knowledge, go to kb_sensing to be
% put in strata (an error when they cannot be).
order_sensor_rules :-
    findall(sensor(Name, Id, Data, Conclusion, Origin),
            ( rule_record(Id, sensor_rule, Name, Origin, _),
              rule_clause(Id, Ref),
              clause(kb_rules:sensor_rule(Name, if Data then Conclusion, _), true, Ref) ),
            Rules0),
    % built-in rules first, then added ones, oldest first
    include([sensor(_, _, _, _, O)]>>(O == builtin), Rules0, Builtin),
    subtract(Rules0, Builtin, Added),
    append(Builtin, Added, Rules),
    maplist([sensor(N, I, D, C, _), sensor(N, I, D, C)]>>true, Rules, Plain),
    set_sensor_rules(Plain).

% ---------------------------------------------------------------------
% Errors as text
% ---------------------------------------------------------------------

%!  error_text(+Error, -Text:string) is det.
%
%   Error as a message for the person who wrote the text: syntax errors
%   as `line L, column C: syntax error: ...`, others as SWI-Prolog prints
%   them. (An error term with unbound variables cannot cross janus, so
%   errors are always turned into text on this side; what an error holds
%   of a user's terms is shrunk first, kb_models:shrunk/3, so that
%   printing it stays small.)
error_text(Error, Text) :-
    small_error(Error, Small),
    message(Small, Text).

% What an error says is shrunk apart from where it happened: a huge (or cyclic)
% term in the one must leave room for the rules named in the other.
small_error(error(Formal, Context), error(SF, SC)) :- !,
    shrunk(Formal, 400, SF),
    (   nonvar(Context), Context = in_rules(Rules, Inner)
    ->  shrunk(Inner, 200, SI), SC = in_rules(Rules, SI)
    ;   shrunk(Context, 200, SC)
    ).
small_error(E, Small) :-
    shrunk(E, 400, Small).

message(error(Formal, Context), Text) :-
    nonvar(Context), Context = in_rules(Rules, Inner), !,
    message(error(Formal, Inner), Said),
    (   culprit_text(Rules, Rule)
    ->  format(string(Text), "~w (in ~w)", [Said, Rule])
    ;   Text = Said
    ).
message(error(syntax_error(What), stream(_, Line, LinePos, _)), Text) :- !,
    Column is LinePos + 1,
    syntax_message(What, Message),
    format(string(Text), "line ~d, column ~d: syntax error: ~w", [Line, Column, Message]).
message(error(syntax_error(What), string(_, CharNo)), Text) :- !,
    Column is CharNo + 1,
    syntax_message(What, Message),
    format(string(Text), "column ~d: syntax error: ~w", [Column, Message]).
message(error(domain_error(rule, Clause), _), Text) :- !,
    format(string(Text), "~W is not a rule of a known kind (instruction, prec, post, sensor_rule, recovery_rule, knowing_that, anticipated, compound_action, ...)",
           [Clause, [quoted(true), max_depth(6)]]).
message(error(permission_error(call, vocabulary, Goal), _), Text) :- !,
    goal_name(Goal, Name),
    format(string(Text), "~w is not in the rule vocabulary: refused ~W (rules and queries may call only the words of GET /rules/vocabulary)",
           [Name, Goal, [quoted(true), max_depth(6)]]).
message(error(permission_error(call, sandboxed, Goal), _), Text) :- !,
    format(string(Text), "unsafe goal refused: ~W (rules may only read the models and the knowledge base)",
           [Goal, [quoted(true), max_depth(6)]]).
message(error(instantiation_error, vocabulary(_)), Text) :- !,
    Text = "a variable is called as a goal: rules and queries may call only goals written out in them (no call/N of a goal made at run time)".
message(error(instantiation_error, Context), Text) :-
    nonvar(Context), Context = sandbox(_, [Goal|_]), !,
    format(string(Text), "unsafe goal refused: ~W calls a goal that cannot be known before it runs",
           [Goal, [quoted(true), max_depth(6)]]).
message(error(permission_error(add, rule, Message), _), Text) :- !,
    format(string(Text), "~w", [Message]).
message(error(domain_error(Domain, Message), _), Text) :-
    memberchk(Domain, [rule_in_place, rule_shape, robot_command, compound_action,
                       representable_code, fact_depth, rule_without_reserved_terms,
                       fact_form, resume_point]),
    string(Message), !,
    format(string(Text), "~w", [Message]).
message(error(domain_error(Domain, What), _), Text) :-
    memberchk(Domain, [knowing_that_head, rule_without_body, tolerance_setting,
                       text_without_quasi_quotations, sensor_strata, postcondition_effects,
                       precondition_list, wording_words]), !,
    domain_message(Domain, Lead),
    (   atomic(What)
    ->  format(string(Text), "~w: ~w", [Lead, What])
    ;   format(string(Text), "~w: ~W", [Lead, What, [quoted(true), max_depth(6)]])
    ).
message(error(resource_error(R), Context), Text) :-
    nonvar(Context), Context = cut_off(Limit, Rules), !,
    cut_off_text(R, Limit, Rules, Text).
message(error(existence_error(setting, kb_settings:Name), _), Text) :- !,
    % value/2 takes an atom for a setting's name: a frame or a part where a
    % number was wanted lands here
    format(string(Text), "~q is neither a number nor the name of a setting (kb/settings.pl), where a value was wanted", [Name]).
message(error(resource_error(tripwire(max_integer_size, Bytes)), _), Text) :- !,
    format(string(Text), "refused: more than ~D bytes in one integer (max_integer_bytes)", [Bytes]).
message(error(resource_error(Setting), Context), Text) :-
    nonvar(Context), Context = bounded(Limit), !,
    format(string(Text), "refused: more than ~D in one step (~w)", [Limit, Setting]).
message(error(resource_error(Setting), Context), Text) :-
    nonvar(Context), Context = rule_limit(Limit, Id), !,
    rule_record(Id, Kind, Name, _, _),
    rule_public_id(Id, Public),
    rule_label(Kind, Name, Label),
    limit_said(Setting, Limit, Said),
    format(string(Text), "rule ~w (~w) ~w (~w)", [Public, Label, Said, Setting]).

message(E, Text) :-
    catch(( '$messages':translate_message(E, Lines, []),
            with_output_to(string(S0), print_message_lines(current_output, '', Lines)),
            split_string(S0, " \n\t", " \n\t", Words0),
            exclude(==(""), Words0, Words),
            atomic_list_concat(Words, ' ', A),
            atom_string(A, Text) ),
          _, fail), !.
message(E, Text) :-
    format(string(Text), "~W", [E, [quoted(true), max_depth(8)]]).

limit_said(max_facts_per_rule, N, S) :- !,
    format(string(S), "concluded more than ~D facts from one reading", [N]).
limit_said(max_facts_per_model, N, S) :- !,
    format(string(S), "took the facts the rules users added conclude in one reading past ~D", [N]).
limit_said(max_model_size, N, S) :- !,
    format(string(S), "took the text the rules users added conclude in one reading past ~D characters", [N]).
limit_said(max_fact_depth, N, S) :- !,
    format(string(S), "made a fact nested more than ~D deep", [N]).
limit_said(_, N, S) :-
    format(string(S), "went past ~D", [N]).

domain_message(knowing_that_head, "knowing_that may not be about this").
domain_message(rule_without_body, "not a clause with a body").
domain_message(tolerance_setting, "a tolerance names a setting of numbers (kb/settings.pl)").
domain_message(text_without_quasi_quotations, "quasi-quotations are not read").
domain_message(sensor_strata, "the sensor rules cannot be ordered").
domain_message(postcondition_effects, "the effects of a postcondition are written out in its head, a list of add(F), del(F), upd(A = V) and if C then [...] else [...]; its body may only compute values, not").
domain_message(precondition_list, "the conditions of a precondition are a list written out in its head, not").
domain_message(wording_words, "a wording is a list of at most 12 strings and the fact's variables, not").

goal_name(G, Name) :-
    (   callable(G), G = M:G1, atom(M), callable(G1)
    ->  functor(G1, N, A), format(atom(Name), "~w:~w/~w (a module-qualified goal)", [M, N, A])
    ;   callable(G)
    ->  functor(G, N, A), format(atom(Name), "~w/~w", [N, A])
    ;   format(atom(Name), "~W", [G, [quoted(true), max_depth(4)]])
    ).

cut_off_text(R, Limit, Rules, Text) :-
    (   R == time
    ->  format(string(Cut), "cut off after ~w s (max_seconds_per_call)", [Limit])
    ;   R == stack
    ->  MB is Limit // (1024 * 1024),
        format(string(Cut), "cut off at ~D MB of Prolog stacks (max_stack_bytes_per_call)", [MB])
    ;   R == look_time
    ->  format(string(Cut), "monitoring too slow: one look at the sensors was cut off after ~w s (max_seconds_per_look)", [Limit])
    ;   R == look_inferences
    ->  format(string(Cut), "monitoring too slow: one look at the sensors was cut off after ~D inferences (max_inferences_per_look and max_inferences_per_look_rule; the built-in rules take about 2,000)", [Limit])
    ;   R == check_inferences
    ->  format(string(Cut), "following the program before it runs was cut off after ~D inferences (max_inferences_per_look and max_inferences_per_check_step)", [Limit])
    ;   R == check_time
    ->  format(string(Cut), "following the program before it runs was cut off after ~w s (max_seconds_per_call)", [Limit])
    ;   format(string(Cut), "cut off after ~D inferences (max_inferences_per_call and max_inferences_per_rule)", [Limit])
    ),
    (   culprit_text(Rules, Rule)
    ->  format(string(Text), "~w in ~w", [Cut, Rule])
    ;   format(string(Text), "~w: a goal that loops or grows without end?", [Cut])
    ).

% The rule to blame among Rules, as users know it: `rule Id (Label)`, or
% `built-in Label`.
culprit_text(Rules, Text) :-
    culprit(Rules, Id),
    rule_record(Id, Kind, Name, Origin, _),
    rule_label(Kind, Name, Label),
    (   Origin == builtin
    ->  format(string(Text), "built-in ~w", [Label])
    ;   rule_public_id(Id, Public),
        format(string(Text), "rule ~w (~w)", [Public, Label])
    ).

%!  rule_label(+Kind, +Name, -Label) is det.
%
%   How a clause is named to users: sensor and recovery rules by their kind
%   and name, other clauses by their name, which says their kind and what
%   they are about (knowing_that next_pickup/1).
rule_label(Kind, Name, Label) :-
    (   memberchk(Kind, [sensor_rule, recovery_rule])
    ->  format(atom(Label), "~w ~w", [Kind, Name])
    ;   Label = Name
    ).

% The rule to blame: the innermost added rule running, else the innermost one.
culprit(Rules, Id) :-
    (   member(Id, Rules), rule_record(Id, _, _, O, _), O \== builtin
    ->  true
    ;   member(Id, Rules), rule_record(Id, _, _, _, _)
    ->  true
    ).

%!  error_rule(+Error, -Rule:dict) is semidet.
%
%   Error is a limit that cut a call off while a rule was running: Rule
%   has its `id` (as users know it), `kind`, `name` and `limit` (`time`
%   or `inferences`).
error_rule(error(resource_error(R), Context), _{id: Public, kind: Kind, name: Name, limit: R}) :-
    nonvar(Context),
    (   Context = cut_off(_, Rules) -> culprit(Rules, Id)
    ;   Context = rule_limit(_, Id)
    ),
    rule_record(Id, Kind, Name, _, _),
    rule_public_id(Id, Public).

syntax_message(What, Message) :-
    atom(What), !,
    atomic_list_concat(Words, '_', What),
    atomic_list_concat(Words, ' ', Message).
syntax_message(What, Message) :-
    format(string(Message), "~w", [What]).

%!  recovery_rule_in_order(-Name, -Rule, -VarNames, -Id) is nondet.
%
%   The recovery rules in the order recovery tries them: rules users
%   added first, oldest first (so that a rule added for a situation the
%   built-in rules also cover is the one used), then the built-in rules
%   in the order of default_rules.pl.
recovery_rule_in_order(Name, Rule, VNs, Id) :-
    (   rule_record(Id, recovery_rule, _, Origin, _), Origin \== builtin
    ;   rule_record(Id, recovery_rule, _, builtin, _)
    ),
    rule_clause(Id, Ref),
    clause(kb_rules:recovery_rule(Name, Rule, VNs), true, Ref).

%!  recovery_rule_for(+Goals:list, -Name, -Rule, -VNs, -Id) is nondet.
%
%   As recovery_rule_in_order/4, the rules that have a goal like one of
%   Goals (by goal_key/2), found through the index rather than by going
%   through every rule.
recovery_rule_for(Goals, Name, Rule, VNs, Id) :-
    (   member(G, Goals), goal_key(G, '$any')     % a goal about anything: every rule
    ->  findall(Rank-Id0, recovery_rank(Id0, Rank), Ranked0)
    ;   findall(Rank-Id0,
                ( member(G, Goals), goal_key(G, K),
                  ( recovery_goal(K, Id0) ; recovery_goal('$any', Id0) ),
                  recovery_rank(Id0, Rank) ),
                Ranked0)
    ),
    sort(Ranked0, Ranked),
    member(_-Id, Ranked),
    rule_clause(Id, Ref),
    clause(kb_rules:recovery_rule(Name, Rule, VNs), true, Ref).

% What a goal is about: its attribute, or not(Attribute); '$any' for a
% goal that is a variable (it is about anything).
goal_key(G, '$any') :- var(G), !.
goal_key(not F, K) :- !,
    (   nonvar(F), fact_attribute(F, A), atom(A) -> K = not(A) ; K = '$any' ).
goal_key(F, K) :-
    (   fact_attribute(F, A), atom(A) -> K = A ; K = '$any' ).

% The recovery rules by rank and by what their goals are about, each
% indexed as it comes (index_recovery_rule/1) and forgotten as it goes.
forget_recovery_rule(Id) :-
    retractall(recovery_rank(Id, _)),
    retractall(recovery_goal(_, Id)).

% A rule's rank: the added ones first, oldest first (ids count up as
% clauses come), then the built-in ones in the order of default_rules.pl.
index_recovery_rule(Id) :-
    (   rule_record(Id, recovery_rule, _, Origin, _),
        rule_clause(Id, Ref),
        clause(kb_rules:recovery_rule(_, to_obtain Gs when _ do _, _), true, Ref)
    ->  atom_concat(r, N0, Id), atom_number(N0, N),
        (   Origin == builtin -> Rank = 1-N ; Rank = 0-N ),
        assertz(recovery_rank(Id, Rank)),
        forall(( member(G, Gs), goal_key(G, K) ), assertz(recovery_goal(K, Id)))
    ;   true                                % not a recovery rule
    ).
